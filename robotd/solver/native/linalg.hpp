// Generalised inverses that never divide by a small singular value (mirrors linalg.py).
#pragma once
#include <Eigen/Dense>

namespace robotd {

using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double RANK_TOL = 1e-6;     // singular values below this (relative) do not constrain
constexpr double DAMP_EPS = 1e-2;     // strict rows: singular values below this are damped ...
constexpr double DAMP_LAMBDA = 1e-2;  // ... with at most this damping

// Inverse singular values for the strict rows, with selective damping of small ones.
inline VectorXd damped_inverse(const VectorXd& s, double eps = DAMP_EPS,
                               double lam = DAMP_LAMBDA) {
  VectorXd out(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    double lam2 = s[i] < eps ? lam * lam * (1.0 - (s[i] / eps) * (s[i] / eps)) : 0.0;
    double denom = s[i] * s[i] + lam2;
    out[i] = denom > 0 ? s[i] / denom : 0.0;
  }
  return out;
}

struct SrWeights {
  VectorXd inv;  // inverse singular values
  double k;      // damping
  double w;      // manipulability
};

// SR-inverse on the singular values of an m x n matrix S (Nakamura & Hanafusa 1986).
inline SrWeights sr_weights(const VectorXd& s, Eigen::Index m, Eigen::Index n, double k0,
                            double w0) {
  double w = 0.0;
  if (m <= n) {
    w = 1.0;
    for (Eigen::Index i = 0; i < s.size(); ++i) w *= s[i];
  }
  double k = w < w0 ? k0 * (1.0 - w / w0) * (1.0 - w / w0) : 0.0;
  VectorXd inv(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    double denom = s[i] * s[i] + k;
    inv[i] = denom > 1e-300 ? s[i] / denom : 0.0;
  }
  return {inv, k, w};
}

}  // namespace robotd
