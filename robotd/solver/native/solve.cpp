#include "solve.hpp"

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <numeric>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include "levels.hpp"

namespace robotd {

bool ActiveSet::has(int j) const {
  for (const auto& l : limits)
    if (l.first == j) return true;
  return false;
}

void ActiveSet::drop(const std::vector<int>& joints) {
  for (int j : joints) {
    for (size_t k = 0; k < limits.size(); ++k) {
      if (limits[k].first == j) {
        limits.erase(limits.begin() + static_cast<long>(k));
        sides.erase(sides.begin() + static_cast<long>(k));
        break;
      }
    }
  }
}

Warm ActiveSet::warm_start() const {
  Warm out;
  for (size_t k = 0; k < limits.size(); ++k) out.emplace_back(limits[k].first, sides[k]);
  std::sort(out.begin(), out.end());
  return out;
}

Solver::Solver(std::shared_ptr<const Model> model, JointSet joints)
    : model_(model), joints_(std::move(joints)), kin_(model), nv_(model->nv()) {}

void Solver::set_problem(std::vector<std::shared_ptr<ContactTrack>> contacts,
                         std::vector<std::shared_ptr<Track>> tracks) {
  contacts_ = std::move(contacts);
  tracks_ = std::move(tracks);
  hull_key_.clear();
  for (const auto& c : contacts_) hull_key_.push_back(c->key);
  stack_ = std::make_unique<RowStack>(nv_, contacts_, tracks_);
  chain_.assign(joints_.idx_v.size(), 0);
  for (const auto& c : contacts_)
    for (int iv : model_->chain_v(c->frame_id))
      for (size_t i = 0; i < joints_.idx_v.size(); ++i)
        if (joints_.idx_v[i] == iv) chain_[i] = 1;
}

Solver::Box Solver::joint_box(const VectorXd& q, const VectorXd& v,
                              const SolverParams& p) const {
  const double dt = p.dt, amax = p.max_acceleration, brake = p.brake_acceleration;
  const size_t n = joints_.idx_q.size();
  const auto ni = static_cast<Eigen::Index>(n);
  Box box{VectorXd(ni), VectorXd(ni), VectorXd::Ones(nv_)};
  VectorXd near(ni);
  const double bdt = brake * dt, inv_dt = 1.0 / dt;
  for (size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    double qi = q[joints_.idx_q[i]], vi = v[joints_.idx_v[i]];
    double d_up = std::max((joints_.upper[k] - qi), 0.0);
    double d_lo = std::max(-(joints_.lower[k] - qi), 0.0);
    double lim_up = std::min(std::sqrt(d_up * (2.0 * brake) + bdt * bdt) - bdt,
                             joints_.max_velocity[k]);
    double lim_lo = std::min(std::sqrt(d_lo * (2.0 * brake) + bdt * bdt) - bdt,
                             joints_.max_velocity[k]);
    double hi = std::min((lim_up - vi) * inv_dt, amax);
    double lo = std::max((-lim_lo - vi) * inv_dt, -amax);
    box.lo[k] = std::min(lo, hi);
    box.hi[k] = std::max(lo, hi);
    near[k] = std::min(d_up, d_lo);
  }
  VectorXd s(ni);
  double smallest = 1.0;
  for (size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    double zone = std::min(p.limit_zone, 0.25 * (joints_.upper[k] - joints_.lower[k]));
    s[k] = near[k] / zone;
    smallest = i == 0 ? s[k] : std::min(smallest, s[k]);
  }
  if (n == 0 || smallest >= 1.0) return box;
  const double smin = p.limit_scale_min;
  for (size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    double si = std::min(s[k], 1.0);
    box.scale[joints_.idx_v[i]] = smin + (1.0 - smin) * si * si * (3.0 - 2.0 * si);
  }
  return box;
}

double Solver::contact_residual(const Problem& pb, const VectorXd& rhs,
                                const VectorXd& a) const {
  const Eigen::Index m1 = pb.m_strict(*stack_);
  if (!m1) return 0.0;
  return (stack_->wjac().topRows(m1) * a - rhs.head(m1)).cwiseAbs().maxCoeff();
}

bool Solver::strict_held(const Problem& pb, const VectorXd& rhs, const VectorXd& a,
                         const VectorXd& start) const {
  if (contact_residual(pb, rhs, a) <= 1e-6) return true;
  const Eigen::Index m = stack_->m_contacts;
  const Eigen::Index m1 = pb.m_strict(*stack_);
  if (m1 > m &&
      (stack_->wjac().middleRows(m, m1 - m) * a - rhs.segment(m, m1 - m)).cwiseAbs().maxCoeff() >
          1e-6)
    return false;
  return m > 0 && (stack_->wjac().topRows(m) * a - contact_acceleration(pb, rhs, start))
                          .cwiseAbs()
                          .maxCoeff() <= CONTACT_TOL;
}

VectorXd Solver::contact_acceleration(const Problem& pb, const VectorXd& rhs,
                                      const VectorXd& start) const {
  const Eigen::Index m = stack_->m_contacts;
  const MatrixXd jc = stack_->wjac().topRows(m);
  StrictResult alone = strict_level(start, nullptr, jc, rhs.head(m), pb.box.scale, DAMP_EPS);
  return jc * alone.a;
}

std::vector<std::string> Solver::strict_broken(const Problem& pb, const VectorXd& rhs,
                                               const Levels& lv) const {
  const VectorXd& a = lv.a;
  std::vector<std::string> out;
  const Eigen::Index m = stack_->m_contacts;
  if (m) {
    const VectorXd got = stack_->wjac().topRows(m) * a;
    if ((got - rhs.head(m)).cwiseAbs().maxCoeff() > CONTACT_TOL &&
        (got - contact_acceleration(pb, rhs, lv.start)).cwiseAbs().maxCoeff() > CONTACT_TOL)
      out.emplace_back("contacts");
  }
  if (!pb.has_chain) return out;
  const double dt = pb.params->dt;
  for (size_t i = 0; i < joints_.idx_v.size(); ++i) {
    if (!chain_[i]) continue;
    const auto k = static_cast<Eigen::Index>(i);
    const double aj = a[joints_.idx_v[i]];
    const double qn = (*pb.q)[joints_.idx_q[i]] + ((*pb.v)[joints_.idx_v[i]] + aj * dt) * dt;
    if (aj > pb.box.hi[k] + BOX_TOL || aj < pb.box.lo[k] - BOX_TOL ||
        qn > joints_.upper[k] + CLAMP_TOL || qn < joints_.lower[k] - CLAMP_TOL)
      out.push_back(joints_.names[i]);
  }
  return out;
}

bool Solver::add_limits(const VectorXd& a, const Box& box, ActiveSet& active,
                        int per_pass) const {
  const size_t n = joints_.idx_v.size();
  std::vector<double> aj(n), excess(n);
  double most = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    aj[i] = a[joints_.idx_v[i]];
    excess[i] = std::max(aj[i] - box.hi[k], box.lo[k] - aj[i]);
    most = std::max(most, excess[i]);
  }
  if (!(most > 1e-9)) return false;
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t x, size_t y) { return -excess[x] < -excess[y]; });
  int added = 0;
  for (size_t i : order) {
    if (excess[i] <= 1e-9 || added == per_pass) break;
    const int j = static_cast<int>(i);
    if (!active.has(j)) {
      const auto k = static_cast<Eigen::Index>(i);
      bool upper = aj[i] > box.hi[k];
      active.limits.emplace_back(j, upper ? box.hi[k] : box.lo[k]);
      active.sides.push_back(upper ? 1 : -1);
      ++added;
    }
  }
  return added > 0;
}

Solver::Pass Solver::levels(const Problem& pb, const VectorXd& rhs, const ActiveSet& active,
                            const Extra* extra, const VectorXd& start) {
  const SolverParams& p = *pb.params;
  const RowStack& st = *stack_;
  const MatrixXd& jac = st.wjac();
  const Eigen::Index m1 = pb.m_strict(st), m_low = pb.m_low(st), n_lim = static_cast<Eigen::Index>(active.limits.size()),
                     n_b = static_cast<Eigen::Index>(active.bounds.size()),
                     n_x = extra ? extra->rows.rows() : 0, m_rest = jac.rows() - m1;
  std::vector<StrictBlock> blocks{{m1, DAMP_EPS}};
  if (n_lim) blocks.push_back({n_lim, DAMP_EPS});
  if (n_b) blocks.push_back({n_b, DAMP_EPS});
  if (extra) blocks.push_back({n_x, EXACT_EPS});
  const Eigen::Index m_s = m1 + n_lim + n_b + n_x;
  const bool plain = !n_lim && !n_b && !n_x;  // the stack's own rows: no copy
  MatrixXd& jac_store = level_jac_;  // kept between ticks: no allocation once sized
  VectorXd& rhs_store = level_rhs_;
  if (!plain) {
    jac_store.resize(m_s + m_rest, nv_);
    rhs_store.resize(m_s + m_rest);
    jac_store.topRows(m1) = jac.topRows(m1);
    rhs_store.head(m1) = rhs.head(m1);
    Eigen::Index r = m1;
    for (const auto& [j, value] : active.limits) {
      jac_store.row(r).setZero();
      jac_store(r, joints_.idx_v[static_cast<size_t>(j)]) = 1.0;
      rhs_store[r++] = value;
    }
    for (const auto& b : active.bounds) {
      jac_store.row(r) = b.row.transpose();
      rhs_store[r++] = b.hi;
    }
    if (extra) {
      jac_store.middleRows(r, n_x) = extra->rows;
      rhs_store.segment(r, n_x) = extra->rhs;
      r += n_x;
    }
    jac_store.bottomRows(m_rest) = jac.bottomRows(m_rest);
    rhs_store.tail(m_rest) = rhs.tail(m_rest);
  }
  const MatrixXd& all_jac = plain ? jac : jac_store;
  const VectorXd& all_rhs = plain ? rhs : rhs_store;
  const VectorXd& scale = pb.box.scale;
  auto fast = stacked_levels(start, all_jac, all_rhs, scale, blocks, m_low, st.m_post,
                             p.sr_k0, p.sr_w0);
  if (fast) return {fast->a, fast->k, fast->w, static_cast<int>(m1), VectorXd(fast->y.segment(m1, n_lim))};
  // The levels one by one.
  Eigen::Index lo = 0;
  MatrixXd first_jac = all_jac.topRows(blocks[0].size);
  StrictResult sr = strict_level(start, nullptr, first_jac, all_rhs.head(blocks[0].size), scale,
                                 blocks[0].eps);
  lo = blocks[0].size;
  int rank = sr.rank;
  for (size_t b = 1; b < blocks.size(); ++b) {
    MatrixXd bj = all_jac.middleRows(lo, blocks[b].size);
    StrictResult nx = strict_level(sr.a, &sr.null, bj, all_rhs.segment(lo, blocks[b].size),
                                   scale, blocks[b].eps);
    sr.a = std::move(nx.a);
    sr.null = std::move(nx.null);
    lo += blocks[b].size;
  }
  const bool has_posture = st.m_post > 0;
  MatrixXd low_jac = jac.middleRows(m1, m_low);
  BestEffortResult be = best_effort_level(sr.a, sr.null, low_jac, rhs.segment(m1, m_low),
                                          scale, p.sr_k0, p.sr_w0, has_posture);
  VectorXd a = be.a;
  if (has_posture) {
    MatrixXd post_jac = jac.bottomRows(st.m_post);
    a = best_effort_level(a, *be.null, post_jac, rhs.tail(st.m_post), scale, p.sr_k0, p.sr_w0,
                          false)
            .a;
  }
  return {a, be.k, be.w, rank, std::nullopt};
}

Solver::Levels Solver::solve_levels(const Problem& pb, const VectorXd& rhs, ActiveSet& active,
                                    const Extra* extra, const VectorXd& offset,
                                    std::vector<int> hinted) {
  const SolverParams& p = *pb.params;
  const VectorXd& scale = pb.box.scale;
  VectorXd start = offset - p.nullspace_damping * (scale.cwiseProduct(scale).cwiseProduct(*pb.v));
  std::optional<std::pair<Pass, ActiveSet>> best;
  Pass result;
  ActiveSet used;
  for (int it = 0; it < p.limit_iterations + 1; ++it) {
    used = active;
    result = levels(pb, rhs, active, extra, start);
    if ((!hinted.empty() || best) && !strict_held(pb, rhs, result.a, start)) {
      if (!hinted.empty()) {  // a warm start the contacts cannot hold: start cold
        active.drop(hinted);
        hinted.clear();
        continue;
      }
      if (best) break;  // these range rows and the contacts cannot all hold: the contacts win
    }
    if (!hinted.empty()) {
      std::vector<int> unneeded;
      if (!result.duals) {
        unneeded = hinted;
      } else {
        for (size_t k = 0; k < active.limits.size(); ++k) {
          int j = active.limits[k].first;
          if (std::find(hinted.begin(), hinted.end(), j) != hinted.end() &&
              active.sides[k] * (*result.duals)[static_cast<Eigen::Index>(k)] > 0.0)
            unneeded.push_back(j);
        }
      }
      if (!unneeded.empty()) {
        active.drop(unneeded);
        for (int j : unneeded) hinted.erase(std::find(hinted.begin(), hinted.end(), j));
        continue;  // solved again without the warm-start rows it did not need
      }
    }
    best = std::make_pair(result, used);
    bool added = add_limits(result.a, pb.box, active);
    if (pb.tilt && active.bounds.empty() && pb.tilt->row.dot(result.a) > pb.tilt->hi + 1e-9) {
      active.bounds.push_back(*pb.tilt);
      added = true;
    }
    if (!added) break;
  }
  if (!best) best = std::make_pair(result, used);
  Levels out;
  out.a = best->first.a;
  out.damping = best->first.k;
  out.manipulability = best->first.w;
  out.rank = best->first.rank;
  out.active = best->second;
  out.start = start;
  const double amax = p.max_acceleration;
  double biggest = 0.0;
  for (int iv : joints_.idx_v) biggest = std::max(biggest, std::abs(out.a[iv]));
  out.clipped = biggest > amax;
  if (out.clipped)
    for (int iv : joints_.idx_v) out.a[iv] = std::min(std::max(out.a[iv], -amax), amax);
  return out;
}

Check Solver::check_of(const Problem& pb, const VectorXd& a, const Support& support) {
  const SolverParams& p = *pb.params;
  VectorXd tau = kin_.rnea(*pb.q, *pb.v, a);
  Vector6d base = tau.head<6>();
  Vector6d world = kin_.joint_placement(1).act_force(base);
  return check(world, support.polygon, support.mu, support.com, support.vcom, p.capture_margin,
               p.ground_z, p.capture, p.zmp_margin);
}

std::optional<std::pair<Solver::Levels, Check>> Solver::corrected(
    const Problem& pb, const VectorXd& rhs, const Check& chk, const Support& support,
    const ActiveSet& active) {
  const SolverParams& p = *pb.params;
  unsigned rows_for = chk.failed;
  std::optional<std::pair<Levels, Check>> result;
  for (int it = 0; it < 2; ++it) {
    Levels lv = correct(pb, rhs, chk, support, active, rows_for);
    if (lv.clipped || lv.a.cwiseAbs().maxCoeff() > p.max_acceleration + 1e-9) break;
    Check after = check_of(pb, lv.a, support);
    result = std::make_pair(lv, after);
    unsigned invalid = after.failed & VALIDITY;
    if ((invalid & ~rows_for) == 0) break;
    rows_for |= invalid;
  }
  if (result && (result->second.failed & VALIDITY) && !(chk.failed & VALIDITY))
    return std::nullopt;
  return result;
}

Solver::Levels Solver::correct(const Problem& pb, const VectorXd& rhs, const Check& chk,
                               const Support& support, ActiveSet active, unsigned rows_for) {
  const SolverParams& p = *pb.params;
  const VectorXd& q = *pb.q;
  const VectorXd& v = *pb.v;
  const Vector3d& com = support.com;
  const double mass = joints_.mass;
  Admissible adm = admissible_wrench(chk, support.polygon, support.mu, mass, com, p.zmp_margin,
                                     p.capture_target, p.capture_gain, p.ground_z);
  const Vector6d& target = adm.wrench;
  if (!base_dynamics_done_) {  // once per tick: every correction of the tick shares them
    mass_rows_ = kin_.crba(q).topRows(6);
    bias_ = kin_.rnea(q, v, VectorXd::Zero(nv_)).head<6>();
    base_dynamics_done_ = true;
  }
  const MatrixXd& mass_rows = mass_rows_;
  const Vector6d& bias = bias_;
  VectorXd a_rb = VectorXd::Zero(nv_);
  Placement base = kin_.joint_placement(1);
  Vector6d target_base = base.act_inv_force(target);
  a_rb.head<6>() = mass_rows.leftCols<6>().partialPivLu().solve(target_base - bias);
  Matrix6d xf = base.dual_action();
  const double z0 = p.ground_z, px = adm.zmp[0], py = adm.zmp[1];
  std::vector<Vector6d> sel;
  std::vector<double> goal, scales;
  Vector6d row;
  row << 0.0, z0, -py, 1.0, 0.0, 0.0;
  sel.push_back(row);
  row << -z0, 0.0, px, 0.0, 1.0, 0.0;
  sel.push_back(row);
  goal = {0.0, 0.0};
  double h = std::max(com[2] - z0, 0.05);
  double moment_scale = 1.0 / (mass * h * h), force_scale = 1.0 / mass;
  scales = {moment_scale, moment_scale};
  if (rows_for & (PULL | FRICTION | CAPTURE)) {
    for (int k = 0; k < 3; ++k) {
      row.setZero();
      row[k] = 1.0;
      sel.push_back(row);
      goal.push_back(target[k]);
      scales.push_back(force_scale);
    }
  }
  if (rows_for & YAW) {
    row << py, -px, 0.0, 0.0, 0.0, 1.0;
    sel.push_back(row);
    goal.push_back(target[5] - (px * target[1] - py * target[0]));
    scales.push_back(moment_scale);
  }
  const auto ns = static_cast<Eigen::Index>(sel.size());
  Eigen::Matrix<double, Eigen::Dynamic, 6> sel_m(ns, 6);
  for (Eigen::Index k = 0; k < ns; ++k) sel_m.row(k) = sel[static_cast<size_t>(k)].transpose();
  sel_m = sel_m * xf;
  Extra extra;
  extra.rows = sel_m * mass_rows;
  extra.rhs = VectorXd(ns);
  VectorXd sb = sel_m * bias;
  for (Eigen::Index k = 0; k < ns; ++k) {
    extra.rows.row(k) *= scales[static_cast<size_t>(k)];
    extra.rhs[k] = scales[static_cast<size_t>(k)] * (goal[static_cast<size_t>(k)] - sb[k]);
  }
  return solve_levels(pb, rhs, active, &extra, a_rb, {});
}

Solver::Try Solver::attempt(const Problem& pb, const VectorXd& rhs, const Warm& warm,
                            const std::optional<Support>& support) {
  ActiveSet active;
  std::vector<int> hinted;
  for (const auto& [j, side] : warm) {
    if (j < 0 || j >= static_cast<int>(joints_.idx_v.size()) || active.has(j)) continue;
    active.limits.emplace_back(j, side > 0 ? pb.box.hi[j] : pb.box.lo[j]);
    active.sides.push_back(side);
    hinted.push_back(j);
  }
  Try out;
  out.levels = solve_levels(pb, rhs, active, nullptr, VectorXd::Zero(nv_), hinted);
  out.demoted = pb.demoted;
  if (!support) {
    out.check = Check::none();
    out.broken = strict_broken(pb, rhs, out.levels);
    return out;
  }
  Check chk = check_of(pb, out.levels.a, *support);
  out.check = chk;
  out.failed = chk.failed;
  if (!pb.params->consistency || chk.valid_all()) {
    out.broken = strict_broken(pb, rhs, out.levels);
    return out;
  }
  auto fixed = corrected(pb, rhs, chk, *support, out.levels.active);
  if (!fixed) {
    out.rejected = true;
    out.broken = strict_broken(pb, rhs, out.levels);
    return out;
  }
  out.levels = std::move(fixed->first);
  out.check = fixed->second;
  out.corrected = true;
  out.broken = strict_broken(pb, rhs, out.levels);
  return out;
}

std::optional<Solver::Try> Solver::fallback(const Problem& pb, const VectorXd& rhs,
                                            const Support& support, Try first) {
  std::vector<Try> tries;
  tries.push_back(std::move(first));
  struct Step {
    double scale;
    int everything;
    bool coast;
    bool demote;
  };
  std::vector<Step> plan;
  for (double s : pb.params->fallback_scales) plan.push_back({s, 0, false, false});
  plan.push_back({0.0, 1, false, false});
  plan.push_back({0.0, 1, true, false});
  const RowStack& st = *stack_;
  if (st.m_strict > st.m_contacts) {
    plan.push_back({0.0, 1, false, true});
    plan.push_back({0.0, 1, true, true});
  }
  Problem demoted = pb;
  demoted.demoted = true;
  std::vector<std::tuple<double, std::vector<std::string>, bool, bool>> done;
  for (const auto& step : plan) {
    const VectorXd& mask = st.yield_mask[step.everything];
    const auto& names = st.yield_names[step.everything];
    auto key = std::make_tuple(step.scale, names, step.coast, step.demote);
    if (names.empty() || std::find(done.begin(), done.end(), key) != done.end()) continue;
    done.push_back(key);
    VectorXd scaled = rhs - (1.0 - step.scale) * st.drive.cwiseProduct(mask);
    if (step.coast) scaled += st.damping.cwiseProduct(mask);
    Try t = attempt(step.demote ? demoted : pb, scaled, {}, support);
    t.track_scale = step.scale;
    t.gave_way = names;
    if (t.ok()) return t;
    tries.push_back(std::move(t));
  }
  for (auto& t : tries)
    if (t.integrable()) return t;
  return std::nullopt;
}

namespace {

// Why no try of a tick could be integrated, from its first try (solve.py hold_reason).
std::string hold_reason(const std::vector<std::string>& broken, const Check& chk) {
  if (!broken.empty()) {
    std::string joints;
    for (const auto& b : broken) {
      if (b == "contacts") continue;
      joints += (joints.empty() ? "" : ", ") + b;
    }
    if (!joints.empty())
      return "no motion keeps the contacts with " + joints + " inside the range it can stop in";
    return "no motion keeps the contacts";
  }
  std::string failed;
  for (const auto& name : check_names(chk.failed & VALIDITY))
    failed += (failed.empty() ? "" : ", ") + name;
  char margin[64];
  std::snprintf(margin, sizeof margin, "%.1f", 1e3 * chk.zmp_margin);
  return "every motion the tracks could give way to fails the consistency check (" + failed +
         "; ZMP " + margin + " mm inside)";
}

}  // namespace

VectorXd Solver::load_shares(const Vector6d& base_wrench) {
  const Vector6d w = kin_.joint_placement(1).act_force(base_wrench);
  const double fx = w[0], fy = w[1], fz = w[2], nx = w[3], ny = w[4];
  const auto k = static_cast<Eigen::Index>(contacts_.size());
  if (!(fz > 1e-9)) return VectorXd::Constant(k, 1.0 / static_cast<double>(k));
  VectorXd dist(k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const ContactTrack& c = *contacts_[static_cast<size_t>(i)];
    const Placement m = kin_.placement(c.frame_id);
    const double tx = m.translation[0], ty = m.translation[1], z = m.translation[2];
    const double dx = (z * fx - ny) / fz - tx, dy = (z * fy + nx) / fz - ty;
    const double lx = m.rotation(0, 0) * dx + m.rotation(1, 0) * dy,
                 ly = m.rotation(0, 1) * dx + m.rotation(1, 1) * dy;  // the ZMP, sole frame
    double outside = -std::numeric_limits<double>::infinity();
    for (Eigen::Index e = 0; e < c.split_edges.rows(); ++e)
      outside = std::max(outside, c.split_edges(e, 2) - c.split_edges(e, 0) * lx -
                                      c.split_edges(e, 1) * ly);
    dist[i] = std::max(outside, 0.0) + SHARE_EPS;
  }
  double prod = 1.0;
  for (Eigen::Index i = 0; i < k; ++i) prod *= dist[i];
  VectorXd shares(k);
  double total = 0.0;
  for (Eigen::Index i = 0; i < k; ++i) {
    shares[i] = prod / dist[i];
    total += shares[i];
  }
  for (Eigen::Index i = 0; i < k; ++i) shares[i] /= total;
  return shares;
}

Forces Solver::forces(const VectorXd& q, const VectorXd& v, const VectorXd& a) {
  if (!(kin_.q().size() == q.size() && kin_.q() == q && kin_.v() == v)) kin_.update(q, v);
  Forces out;
  out.tau = kin_.rnea(q, v, a);
  const auto k = static_cast<Eigen::Index>(contacts_.size());
  if (!joints_.free || k == 0) {
    out.wrenches.resize(0, 6);  // an airborne robot: the base rows cannot be met
    return out;
  }
  MatrixXd jac(6 * k, nv_);
  VectorXd winv(6 * k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const ContactTrack& c = *contacts_[static_cast<size_t>(i)];
    jac.middleRows(6 * i, 6) = kin_.frame(c.frame_id).jacobian;
    winv.segment<6>(6 * i) = c.split_winv;
  }
  const Vector6d base = out.tau.head<6>();
  if (k > 1) {
    const VectorXd shares = load_shares(base);
    for (Eigen::Index i = 0; i < k; ++i) winv.segment<6>(6 * i) *= shares[i];
  }
  const MatrixXd g = jac.leftCols<6>().transpose();  // 6 × 6k: the wrenches on the base
  const Matrix6d normal = (g * winv.asDiagonal()) * g.transpose();
  Vector6d x;
  Eigen::LLT<Matrix6d> llt(normal);
  if (llt.info() == Eigen::Success && (llt.matrixLLT().diagonal().array() > 0.0).all()) {
    x = llt.solve(base);
  } else {  // numpy's lstsq: singular values below 6 eps of the largest count as zero
    Eigen::JacobiSVD<Matrix6d> svd(normal, Eigen::ComputeFullU | Eigen::ComputeFullV);
    svd.setThreshold(6.0 * std::numeric_limits<double>::epsilon());
    x = svd.solve(base);
  }
  const VectorXd lam = winv.cwiseProduct(g.transpose() * x);
  out.tau.noalias() -= jac.transpose() * lam;
  out.wrenches = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>>(
      lam.data(), k, 6);
  return out;
}

Solution Solver::solve(double t, const VectorXd& q, const VectorXd& v, const Warm& warm,
                       const SolverParams& params) {
  kin_.update(q, v);
  base_dynamics_done_ = false;
  std::vector<Vector2d> corners;  // of every sole, world xy
  double mu = std::numeric_limits<double>::infinity();
  for (const auto& c : contacts_) {
    Placement m = kin_.placement(c->frame_id);
    Eigen::Matrix<double, 2, 4> h;  // the first two rows of the sole frame's homogeneous matrix
    h.leftCols<3>() = m.rotation.topRows<2>();
    h.col(3) = m.translation.head<2>();
    const Eigen::MatrixXd w = h * c->corners_h;  // 2 x K
    for (Eigen::Index k = 0; k < w.cols(); ++k) corners.emplace_back(w(0, k), w(1, k));
    mu = std::min(mu, c->mu);
  }
  Polygon polygon = hull_.polygon(hull_key_, corners);
  const bool balancing = joints_.free && !contacts_.empty() && params.consistency;
  stack_->for_step(params.dt);
  stack_->assemble(kin_, t, v, balancing && params.com_in_support ? &polygon : nullptr,
                   params.zmp_margin + params.capture_margin);
  Problem pb{&params, &q, &v, joint_box(q, v, params), std::nullopt};
  pb.has_chain = std::find(chain_.begin(), chain_.end(), 1) != chain_.end();
  if (joints_.free && params.has_max_tilt)
    pb.tilt = tilt_row(kin_, v, params.max_tilt, params.brake_acceleration,
                       params.max_acceleration, params.dt);
  std::optional<Support> support;
  if (joints_.free && !contacts_.empty()) {
    const ComKinematics& c = kin_.com();
    support = Support{polygon, mu, c.c, c.vc};
  }
  const VectorXd& rhs = stack_->rhs;  // assembled once: the tries only read it
  Try first = attempt(pb, rhs, warm, support);
  const unsigned failed = first.failed;
  std::optional<Try> picked;
  std::vector<std::string> first_broken;
  Check first_check;
  if (balancing && support && !first.ok()) {
    first_broken = first.broken;
    first_check = first.check;
    Levels first_levels = first.levels;
    picked = fallback(pb, rhs, *support, std::move(first));
    if (!picked) {  // nothing may be integrated: the motion holds
      Solution out;
      out.a = VectorXd::Zero(nv_);
      out.wrench = first_check.wrench;
      out.zmp = first_check.zmp;
      out.polygon = polygon;
      out.valid = false;
      out.failed = failed;
      out.corrected = false;
      out.zmp_margin = first_check.zmp_margin;
      out.capture_point = first_check.capture_point;
      out.capture_margin = first_check.capture_margin;
      for (size_t i = 0; i < stack_->names.size(); ++i)
        out.track_errors.emplace_back(stack_->names[i], stack_->errors[i]);
      out.damping = first_levels.damping;
      out.manipulability = first_levels.manipulability;
      out.high_rank = first_levels.rank;
      out.track_scale = 0.0;
      for (size_t i = contacts_.size(); i < stack_->names.size(); ++i)
        out.gave_way.push_back(stack_->names[i]);
      out.held = true;
      out.hold_reason = hold_reason(first_broken, first_check);
      return out;
    }
  } else {
    picked = std::move(first);
  }
  Try& chosen = *picked;
  Solution out;
  const Levels& lv = chosen.levels;
  const Check& chk = chosen.check;
  out.a = lv.a;
  out.wrench = chk.wrench;
  out.zmp = chk.zmp;
  out.polygon = polygon;
  out.valid = chosen.valid();
  out.failed = failed;
  out.corrected = chosen.corrected;
  out.zmp_margin = chk.zmp_margin;
  out.capture_point = chk.capture_point;
  out.capture_margin = chk.capture_margin;
  for (size_t i = 0; i < stack_->names.size(); ++i)
    out.track_errors.emplace_back(stack_->names[i], stack_->errors[i]);
  out.damping = lv.damping;
  out.manipulability = lv.manipulability;
  out.high_rank = lv.rank;
  Warm sorted = lv.active.warm_start();
  for (const auto& [j, side] : sorted) out.limited.push_back(joints_.names[static_cast<size_t>(j)]);
  if (!lv.active.bounds.empty()) out.limited.emplace_back("base_tilt");
  out.active = sorted;
  out.track_scale = chosen.track_scale;
  out.demoted = chosen.demoted;
  std::vector<std::string> gave;
  for (const auto& n : stack_->held) gave.push_back(n);
  for (const auto& n : chosen.gave_way) gave.push_back(n);
  for (const auto& n : gave)
    if (std::find(out.gave_way.begin(), out.gave_way.end(), n) == out.gave_way.end())
      out.gave_way.push_back(n);
  return out;
}

}  // namespace robotd
