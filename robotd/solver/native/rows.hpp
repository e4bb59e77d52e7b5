// The rows of one tick, stacked by level (mirrors rows.py): strict (contacts, then `high`
// tracks), tracks (`low`), posture; the feedback for all rows at once, the CoM targets held
// inside the support, the drive and damping a fallback scales back.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "consistency.hpp"
#include "tracks/base.hpp"
#include "tracks/contact.hpp"

namespace robotd {

class RowStack {
 public:
  RowStack(int nv, const std::vector<std::shared_ptr<ContactTrack>>& contacts,
           const std::vector<std::shared_ptr<Track>>& tracks);

  // Fill the rows at time t; the weighted J and right-hand side are `wjac()` and `rhs`.
  // `support` (may be empty): CoM targets held at least `margin` inside it.
  void assemble(Kinematics& kin, double t, const VectorXd& v, const Polygon* support,
                double margin);

  // The contact rows' gains for a step of dt: at least K_p = 1/dt², K_d = 1/dt, the
  // configured ones when stiffer (mirrors RowStack.for_step).
  void for_step(double dt);

  const MatrixXd& wjac() const { return weighted_ ? wjac_ : jac_; }
  Eigen::Index m_strict = 0, m_low = 0, m_post = 0;
  Eigen::Index m_contacts = 0;  // the first rows: the contacts'
  VectorXd rhs, drive, damping;
  std::vector<std::string> names;
  std::vector<double> errors;      // |error| per item, after `assemble`
  std::vector<std::string> held;   // the tracks held inside the support, after `assemble`
  // Row masks and names of the tracks that give way in a fallback (never the contacts):
  // [0] the choreography's tracks, [1] every track.
  VectorXd yield_mask[2];
  std::vector<std::string> yield_names[2];

 private:
  std::vector<std::shared_ptr<Track>> items_;
  std::vector<Eigen::Index> start_;
  MatrixXd jac_, wjac_;
  VectorXd error_, drift_, kp_, kd_, weights_, report_mask_, drift_scale_;
  VectorXd contact_kp_, contact_kd_;  // the contacts' configured gains
  double step_ = -1.0;                // the dt the contact rows' gains are for
  bool weighted_ = false, has_report_mask_ = false, drift_scaled_ = false;
  std::vector<Eigen::Index> g_start_, g_end_;
  std::vector<double> g_limit_;
  std::vector<int> row_part_;
  bool constant_done_ = false;
};

}  // namespace robotd
