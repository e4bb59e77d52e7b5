#include "rows.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace robotd {

RowStack::RowStack(int nv, const std::vector<std::shared_ptr<ContactTrack>>& contacts,
                   const std::vector<std::shared_ptr<Track>>& tracks) {
  std::vector<std::shared_ptr<Track>> strict(contacts.begin(), contacts.end());
  for (const auto& t : tracks)
    if (t->priority == Priority::high) strict.push_back(t);
  const size_t n_strict = strict.size();
  items_ = strict;
  for (Priority p : {Priority::low, Priority::posture})
    for (const auto& t : tracks)
      if (t->priority == p) items_.push_back(t);
  Eigen::Index m = 0;
  for (size_t i = 0; i < items_.size(); ++i) {
    const Track& t = *items_[i];
    start_.push_back(m);
    if (i < n_strict) m_strict += t.n_rows;
    else if (t.priority == Priority::low) m_low += t.n_rows;
    else m_post += t.n_rows;
    m += t.n_rows;
    names.push_back(t.name);
  }
  start_.push_back(m);
  for (const auto& c : contacts) m_contacts += c->n_rows;
  jac_ = MatrixXd::Zero(m, nv);
  wjac_ = MatrixXd::Zero(m, nv);
  error_ = drift_ = rhs = drive = damping = VectorXd::Zero(m);
  kp_.resize(m);
  kd_.resize(m);
  drift_scale_.resize(m);
  weights_.resize(m);
  report_mask_ = VectorXd::Ones(m);
  row_part_.assign(static_cast<size_t>(m), 0);
  for (size_t i = 0; i < items_.size(); ++i) {
    const Track& t = *items_[i];
    const Eigen::Index a = start_[i], n = t.n_rows;
    kp_.segment(a, n).setConstant(t.gains.kp);
    kd_.segment(a, n).setConstant(t.gains.kd);
    drift_scale_.segment(a, n).setConstant(t.drift_scale);
    weights_.segment(a, n).setConstant(i < n_strict ? 1.0 : t.weight);
    for (const auto& g : t.clip_groups) {
      if (!(g.limit > 0))
        throw std::invalid_argument("track '" + t.name + "': clip limit must be positive");
      for (Eigen::Index r = a + g.a; r < a + g.b; ++r)
        row_part_[static_cast<size_t>(r)] = static_cast<int>(g_start_.size());
      g_start_.push_back(a + g.a);
      g_end_.push_back(a + g.b);
      g_limit_.push_back(g.limit);
    }
    if (t.report_a >= 0) {
      report_mask_.segment(a, n).setZero();
      report_mask_.segment(a + t.report_a, t.report_b - t.report_a).setOnes();
      has_report_mask_ = true;
    }
  }
  weighted_ = (weights_.array() != 1.0).any();
  drift_scaled_ = (drift_scale_.array() != 1.0).any();
  contact_kp_ = kp_.head(m_contacts);
  contact_kd_ = kd_.head(m_contacts);
  for (int everything = 0; everything < 2; ++everything) {
    yield_mask[everything] = VectorXd::Zero(m);
    for (size_t k = 0; k < items_.size(); ++k) {
      if (k < contacts.size() || (items_[k]->balance && !everything)) continue;
      yield_mask[everything].segment(start_[k], items_[k]->n_rows).setOnes();
      yield_names[everything].push_back(items_[k]->name);
    }
  }
  errors.assign(items_.size(), 0.0);
}

void RowStack::for_step(double dt) {
  if (dt == step_) return;
  kp_.head(m_contacts) = contact_kp_.cwiseMax(1.0 / (dt * dt));
  kd_.head(m_contacts) = contact_kd_.cwiseMax(1.0 / dt);
  step_ = dt;
}

void RowStack::assemble(Kinematics& kin, double t, const VectorXd& v, const Polygon* support,
                        double margin) {
  if (!constant_done_) {
    for (size_t i = 0; i < items_.size(); ++i)
      if (items_[i]->constant_jacobian)
        jac_.middleRows(start_[i], items_[i]->n_rows) = items_[i]->jacobian(kin);
    constant_done_ = true;
  }
  std::vector<std::optional<Feed>> moving(items_.size());
  for (size_t i = 0; i < items_.size(); ++i) {
    const Eigen::Index a = start_[i], n = items_[i]->n_rows;
    moving[i] = items_[i]->fill(kin, t, jac_.middleRows(a, n), error_.segment(a, n),
                                drift_.segment(a, n));
  }
  VectorXd& e = error_;
  std::vector<std::pair<size_t, double>> held_norm;
  held.clear();
  if (support && support->size() >= 3) {
    std::vector<Edge> edges;
    bool have_edges = false;
    for (size_t i = 0; i < items_.size(); ++i) {
      if (!items_[i]->in_support) continue;
      if (!have_edges) {
        edges = polygon_edges(*support);
        have_edges = true;
      }
      Vector2d goal = items_[i]->target_xy(t);
      if (signed_margin(*support, goal, edges) >= margin) continue;
      Vector2d inside = clamp_into(shrink(*support, margin), goal);
      const Eigen::Index a = start_[i], n = items_[i]->n_rows;
      held_norm.emplace_back(i, std::sqrt(e.segment(a, n).squaredNorm()));
      e.segment<2>(a) += inside - goal;
      moving[i].reset();
      held.push_back(items_[i]->name);
    }
  }
  const Eigen::Index m = e.size();
  VectorXd e2 = e.cwiseProduct(e);
  std::vector<double> part(g_start_.size());
  for (size_t g = 0; g < g_start_.size(); ++g) {
    double sq = e2.segment(g_start_[g], g_end_[g] - g_start_[g]).sum();
    part[g] = g_limit_[g] / std::max(std::sqrt(sq), g_limit_[g]);
  }
  for (Eigen::Index r = 0; r < m; ++r)
    rhs[r] = kp_[r] * e[r] * part[static_cast<size_t>(row_part_[static_cast<size_t>(r)])];
  drive = rhs;
  damping = kd_.cwiseProduct(jac_ * v);
  rhs -= damping;
  if (drift_scaled_)
    rhs -= drift_.cwiseProduct(drift_scale_);
  else
    rhs -= drift_;
  for (size_t i = 0; i < items_.size(); ++i) {
    const Eigen::Index a = start_[i], n = items_[i]->n_rows;
    double t_sq = e2.segment(a, n).sum();
    if (moving[i] && t_sq <= items_[i]->max_error * items_[i]->max_error) {
      VectorXd ff = moving[i]->acceleration + kd_[a] * moving[i]->velocity;
      rhs.segment(a, n) += ff;
      drive.segment(a, n) += ff;
    }
    errors[i] = std::sqrt(has_report_mask_
                              ? e2.segment(a, n).cwiseProduct(report_mask_.segment(a, n)).sum()
                              : t_sq);
  }
  for (const auto& [i, norm] : held_norm) errors[i] = norm;
  if (weighted_) {
    wjac_ = weights_.asDiagonal() * jac_;
    rhs.array() *= weights_.array();
    drive.array() *= weights_.array();
    damping.array() *= weights_.array();
  }
}

}  // namespace robotd
