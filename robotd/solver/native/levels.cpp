#include "levels.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <vector>

namespace robotd {

namespace {

// A factor is trusted for a null-space projector only while G's smallest eigenvalue stays above
// this fraction of its largest diagonal entry (levels.py: _REL_EIG).
constexpr double REL_EIG = 1e-8;

// In-place lower Cholesky factor of the lower triangle of g (column by column, each column
// updated by the ones before: contiguous axpys, no allocation). LAPACK dpotrf's test: false when
// a pivot is <= 0 or NaN. The strict upper triangle is left as it was.
bool cholesky_inplace(Eigen::Ref<MatrixXd> g) {
  const Eigen::Index m = g.rows();
  const Eigen::Index ld = g.outerStride();
  double* a = g.data();
  for (Eigen::Index j = 0; j < m; ++j) {
    double* cj = a + j * ld;
    Eigen::Index k = 0;
    // Four columns at a time (one pass over column j instead of four); the subtractions stay
    // in the order k = 0, 1, 2, ... for every entry.
    for (; k + 4 <= j; k += 4) {
      const double *c0 = a + k * ld, *c1 = c0 + ld, *c2 = c1 + ld, *c3 = c2 + ld;
      const double l0 = c0[j], l1 = c1[j], l2 = c2[j], l3 = c3[j];
      for (Eigen::Index i = j; i < m; ++i)
        cj[i] = (((cj[i] - l0 * c0[i]) - l1 * c1[i]) - l2 * c2[i]) - l3 * c3[i];
    }
    for (; k < j; ++k) {
      const double* ck = a + k * ld;
      const double ljk = ck[j];
      for (Eigen::Index i = j; i < m; ++i) cj[i] -= ljk * ck[i];
    }
    const double ajj = cj[j];
    if (!(ajj > 0.0)) return false;
    const double d = std::sqrt(ajj);
    cj[j] = d;
    const double inv = 1.0 / d;
    for (Eigen::Index i = j + 1; i < m; ++i) cj[i] *= inv;
  }
  return true;
}

// Lower Cholesky factor of g (the same test), into c (its strict upper triangle zero).
bool cholesky(const MatrixXd& g, MatrixXd& c) {
  c = g.triangularView<Eigen::Lower>();
  return cholesky_inplace(c);
}

MatrixXd lower_inverse(const MatrixXd& c) {
  MatrixXd li = MatrixXd::Identity(c.rows(), c.cols());
  c.triangularView<Eigen::Lower>().solveInPlace(li);
  return li;
}

struct Factor {
  bool ok = false;
  MatrixXd li;      // L^-1
  double lam = 0;   // lower bound of lambda_min(g)
  double det = 0;   // det(L)
};

Factor inverse_factor(const MatrixXd& g) {
  Factor f;
  MatrixXd c;
  if (!cholesky(g, c)) return f;
  if (c.diagonal().minCoeff() < 1e-150) return f;
  f.li = lower_inverse(c);
  f.ok = true;
  f.lam = 1.0 / f.li.squaredNorm();
  f.det = c.diagonal().prod();
  return f;
}

MatrixXd scaled(const MatrixXd& jac, const VectorXd& scale) {
  return jac * scale.asDiagonal();
}

double row_scale2(const MatrixXd& js) {
  double best = js.rows() ? js.rowwise().squaredNorm().maxCoeff() : 0.0;
  return std::max(best, 1e-300);
}

// Rows of V^T kept (singular values above the rank cut).
MatrixXd kept_rows(const Eigen::JacobiSVD<MatrixXd>& svd, double ref2) {
  const VectorXd& sv = svd.singularValues();
  double cut = RANK_TOL * std::max(sv.size() ? sv[0] : 0.0, std::sqrt(ref2) * 1e-4);
  Eigen::Index r = 0;
  while (r < sv.size() && sv[r] > cut) ++r;  // sorted decreasing
  return svd.matrixV().leftCols(r).transpose();
}

}  // namespace

StrictResult strict_level(const VectorXd& a, const MatrixXd* null, const MatrixXd& jac,
                          const VectorXd& rhs, const VectorXd& scale, double eps) {
  const Eigen::Index m = jac.rows(), n = jac.cols();
  MatrixXd js = scaled(jac, scale);
  MatrixXd s_mat = null ? MatrixXd(js * *null) : js;
  MatrixXd nul = null ? *null : MatrixXd::Identity(n, n);
  if (m == 0) return {a, nul, 0};
  VectorXd d = rhs - jac * a;
  MatrixXd g = s_mat * s_mat.transpose();
  double ref2 = row_scale2(js);
  Factor f = inverse_factor(g);
  if (f.ok && f.lam > std::max(4.0 * eps * eps, REL_EIG * ref2)) {
    MatrixXd w = f.li * s_mat;
    VectorXd step = w.transpose() * (f.li * d);
    return {a + scale.cwiseProduct(step), nul - w.transpose() * w, static_cast<int>(m)};
  }
  Eigen::JacobiSVD<MatrixXd> svd(s_mat, Eigen::ComputeThinU | Eigen::ComputeThinV);
  VectorXd inv = damped_inverse(svd.singularValues(), eps);
  VectorXd step = svd.matrixV() * inv.cwiseProduct(svd.matrixU().transpose() * d);
  MatrixXd v_r = kept_rows(svd, ref2);
  return {a + scale.cwiseProduct(step), nul - v_r.transpose() * v_r,
          static_cast<int>(v_r.rows())};
}

BestEffortResult best_effort_level(const VectorXd& a, const MatrixXd& null, const MatrixXd& jac,
                                   const VectorXd& rhs, const VectorXd& scale, double k0,
                                   double w0, bool need_null) {
  const Eigen::Index m = jac.rows(), n = jac.cols();
  if (m == 0) return {a, null, 0.0, 1.0};
  MatrixXd js = scaled(jac, scale);
  MatrixXd s_mat = js * null;
  VectorXd d = rhs - jac * a;
  MatrixXd g = s_mat * s_mat.transpose();
  double ref2 = row_scale2(js);
  Factor li = m <= n ? inverse_factor(g) : Factor();
  double w = li.ok ? li.det : 0.0;
  double k = w < w0 ? k0 * (1.0 - w / w0) * (1.0 - w / w0) : 0.0;
  bool well = li.ok && li.lam > REL_EIG * ref2;
  Factor lk;
  bool lk_is_li = false;
  if (k > 0) {
    g.diagonal().array() += k;
    lk = inverse_factor(g);
  } else if (well) {
    lk = li;
    lk_is_li = true;
  }
  if (!lk.ok || (need_null && !well)) {
    Eigen::JacobiSVD<MatrixXd> svd(s_mat, Eigen::ComputeThinU | Eigen::ComputeThinV);
    SrWeights sr = sr_weights(svd.singularValues(), m, n, k0, w0);
    VectorXd step = svd.matrixV() * sr.inv.cwiseProduct(svd.matrixU().transpose() * d);
    VectorXd out = a + scale.cwiseProduct(step);
    if (!need_null) return {out, std::nullopt, sr.k, sr.w};
    MatrixXd v_r = kept_rows(svd, ref2);
    return {out, MatrixXd(null - v_r.transpose() * v_r), sr.k, sr.w};
  }
  MatrixXd wk = lk.li * s_mat;
  VectorXd out = a + scale.cwiseProduct(wk.transpose() * (lk.li * d));
  if (!need_null) return {out, std::nullopt, k, w};
  MatrixXd w_u = lk_is_li ? wk : MatrixXd(li.li * s_mat);
  return {out, MatrixXd(null - w_u.transpose() * w_u), k, w};
}

namespace {

// Scratch of `stacked_levels`, kept between ticks (no allocation once the sizes have been seen).
struct StackedScratch {
  MatrixXd s, dense, g, block;
  VectorXd d, y, x;
  std::vector<Eigen::Index> dense_rows, unit_col;
  std::vector<double> unit_val;
};

// G = S Sᵀ (lower triangle) with the rows of S that have one non-zero (posture rows, joint-range
// rows) taken as such: their entries of G are single products, the same numbers a dense product
// gives (the other terms are exact zeros); only the dense rows go through a matrix product.
void gram_lower(const MatrixXd& s, StackedScratch& w) {
  const Eigen::Index m = s.rows(), n = s.cols();
  w.dense_rows.clear();
  w.unit_col.assign(static_cast<size_t>(m), -1);
  w.unit_val.assign(static_cast<size_t>(m), 0.0);
  for (Eigen::Index i = 0; i < m; ++i) {
    Eigen::Index nnz = 0, col = -1;
    for (Eigen::Index c = 0; c < n && nnz < 2; ++c)
      if (s(i, c) != 0.0) {
        ++nnz;
        col = c;
      }
    if (nnz == 1 && std::isfinite(s(i, col))) {
      w.unit_col[static_cast<size_t>(i)] = col;
      w.unit_val[static_cast<size_t>(i)] = s(i, col);
    } else {
      w.dense_rows.push_back(i);
    }
  }
  const auto nd = static_cast<Eigen::Index>(w.dense_rows.size());
  w.g.resize(m, m);
  if (nd) {
    w.dense.resize(nd, n);
    for (Eigen::Index k = 0; k < nd; ++k) w.dense.row(k) = s.row(w.dense_rows[static_cast<size_t>(k)]);
    w.block.setZero(nd, nd);
    w.block.selfadjointView<Eigen::Lower>().rankUpdate(w.dense);
    for (Eigen::Index b = 0; b < nd; ++b)
      for (Eigen::Index a = b; a < nd; ++a)
        w.g(w.dense_rows[static_cast<size_t>(a)], w.dense_rows[static_cast<size_t>(b)]) =
            w.block(a, b);
  }
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::Index ci = w.unit_col[static_cast<size_t>(i)];
    if (ci < 0) continue;
    const double vi = w.unit_val[static_cast<size_t>(i)];
    for (Eigen::Index j = 0; j < m; ++j) {
      const Eigen::Index cj = w.unit_col[static_cast<size_t>(j)];
      double x;
      if (cj >= 0) x = cj == ci ? vi * w.unit_val[static_cast<size_t>(j)] : 0.0;
      else x = vi * s(j, ci);
      if (j <= i) w.g(i, j) = x;
      else w.g(j, i) = x;
    }
  }
}

// ‖L⁻¹‖_F² of a lower-triangular block: its inverse column by column by forward substitution
// (as dtrtri), summing the squares (no matrix is formed).
double inverse_sq_norm(const Eigen::Ref<const MatrixXd>& l, VectorXd& x) {
  const Eigen::Index m = l.rows();
  x.resize(m);
  double total = 0.0;
  for (Eigen::Index j = 0; j < m; ++j) {
    for (Eigen::Index i = j; i < m; ++i) {
      double sum = i == j ? 1.0 : 0.0;
      for (Eigen::Index k = j; k < i; ++k) sum -= l(i, k) * x[k];
      x[i] = sum / l(i, i);
      total += x[i] * x[i];
    }
  }
  return total;
}

// Solve L Lᵀ y = y in place (L: the lower triangle of c), by substitution.
void cholesky_solve(const MatrixXd& c, VectorXd& y) {
  const Eigen::Index m = c.rows();
  for (Eigen::Index i = 0; i < m; ++i) {  // L z = y
    double sum = y[i];
    for (Eigen::Index k = 0; k < i; ++k) sum -= c(i, k) * y[k];
    y[i] = sum / c(i, i);
  }
  for (Eigen::Index i = m - 1; i >= 0; --i) {  // Lᵀ y = z: column i of L below the diagonal
    double sum = y[i];
    for (Eigen::Index k = i + 1; k < m; ++k) sum -= c(k, i) * y[k];
    y[i] = sum / c(i, i);
  }
}

}  // namespace

std::optional<StackedResult> stacked_levels(const VectorXd& offset, const MatrixXd& jac,
                                            const VectorXd& rhs, const VectorXd& scale,
                                            const std::vector<StrictBlock>& strict,
                                            Eigen::Index m_low, Eigen::Index m_post, double k0,
                                            double w0) {
  static thread_local StackedScratch w;
  const Eigen::Index n = jac.cols();
  Eigen::Index m_strict = 0;
  for (const auto& b : strict) m_strict += b.size;
  const Eigen::Index m = m_strict + m_low + m_post;
  if (m == 0 || (m_post && m <= n)) return std::nullopt;
  w.s.noalias() = jac * scale.asDiagonal();
  w.d = rhs;
  w.d.noalias() -= jac * offset;
  gram_lower(w.s, w);
  MatrixXd& g = w.g;  // lower triangle
  if (m_post) g.diagonal().tail(m_post).array() += k0;
  // The largest entry of a PSD matrix is on its diagonal (levels.py: g.max()).
  double gmax = -std::numeric_limits<double>::infinity();
  for (Eigen::Index j = 0; j < m; ++j) gmax = std::max(gmax, g.col(j).tail(m - j).maxCoeff());
  const double rel = REL_EIG * gmax;
  if (!cholesky_inplace(g) || !(g.diagonal().array() >= 1e-150).all()) return std::nullopt;
  const Eigen::Index m12 = m_strict + m_low;
  // λ_min of block i's Gram matrix (in the null space of the blocks above) ≥ 1 / ‖L_ii⁻¹‖_F²;
  // the diagonal blocks of the inverse of the block-triangular factor are the L_ii⁻¹.
  Eigen::Index lo = 0;
  for (const auto& b : strict) {
    if (b.size && !(inverse_sq_norm(g.block(lo, lo, b.size, b.size), w.x) *
                        std::max(4.0 * b.eps * b.eps, rel) < 1.0))
      return std::nullopt;
    lo += b.size;
  }
  if (m_low && !(inverse_sq_norm(g.block(m_strict, m_strict, m_low, m_low), w.x) * rel < 1.0))
    return std::nullopt;
  const Eigen::Index hi = m12;
  lo = m_strict;
  double wm = m_low ? g.diagonal().segment(lo, m_low).prod() : 1.0;
  double k = wm < w0 ? k0 * (1.0 - wm / w0) * (1.0 - wm / w0) : 0.0;
  if (k > 0) {
    VectorXd e = g.topLeftCorner(hi, hi).triangularView<Eigen::Lower>().solve(w.d.head(hi));
    MatrixXd l22 = g.block(lo, lo, m_low, m_low).triangularView<Eigen::Lower>();
    MatrixXd g22 = l22 * l22.transpose();
    g22.diagonal().array() += k;
    Eigen::LLT<MatrixXd> c22(g22);
    if (c22.info() != Eigen::Success) return std::nullopt;
    VectorXd z = l22 * e.segment(lo, m_low);
    c22.solveInPlace(z);
    w.d.segment(lo, m_low) -= k * z;
  }
  w.y = w.d;
  cholesky_solve(g, w.y);
  VectorXd x = VectorXd::Zero(n);
  for (size_t k2 = 0; k2 < w.dense_rows.size(); ++k2)
    x.noalias() += w.y[w.dense_rows[k2]] * w.s.row(w.dense_rows[k2]).transpose();
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::Index ci = w.unit_col[static_cast<size_t>(i)];
    if (ci >= 0) x[ci] += w.y[i] * w.unit_val[static_cast<size_t>(i)];
  }
  return StackedResult{offset + scale.cwiseProduct(x), k, wm, w.y};
}

}  // namespace robotd
