// The consistency solver, one tick (mirrors solve.py): strict rows exactly, tracks by SR-inverse
// in their null space, posture beneath, joint-range and tilt rows as an active set, the check
// (8), the correction with its re-solve, and the fallback in which the tracks give way.
#pragma once
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "consistency.hpp"
#include "kinematics.hpp"
#include "rows.hpp"
#include "tilt.hpp"
#include "tracks/base.hpp"
#include "tracks/contact.hpp"

namespace robotd {

// The correction's base rows are met exactly unless rank deficient (solve.py: EXACT_EPS).
constexpr double EXACT_EPS = 1e-6;
// A tick keeps its contacts when a meets their rows to CONTACT_TOL, and a joint its box within
// BOX_TOL; the integrator's clamp lets CLAMP_TOL pass as rounding (tick.py).
constexpr double CONTACT_TOL = 1e-5;
constexpr double BOX_TOL = 1e-9;
constexpr double CLAMP_TOL = 1e-9;

struct SolverParams {
  double dt = 0.005;
  double nullspace_damping = 2.0;
  double sr_k0 = 0.01;
  double sr_w0 = 0.001;
  bool consistency = true;
  bool capture = true;
  double capture_margin = 0.015;
  double capture_target = 0.030;
  double capture_gain = 1.5;
  double zmp_margin = 0.015;
  double ground_z = 0.0;
  int limit_iterations = 6;
  double brake_acceleration = 20.0;
  double max_acceleration = 100.0;
  double limit_zone = 0.15;
  double limit_scale_min = 0.1;
  bool has_max_tilt = true;
  double max_tilt = 0.26;
  std::vector<double> fallback_scales{0.5, 0.0};
  bool com_in_support = true;
};

// The robot's joints as the solver sees them (Workspace).
struct JointSet {
  std::vector<int> idx_q, idx_v;
  VectorXd lower, upper, max_velocity;
  std::vector<std::string> names;
  bool free = true;
  double mass = 0.0;
};

using Warm = std::vector<std::pair<int, int>>;  // (joint index, +1 upper / -1 lower)

struct Solution {
  VectorXd a;
  Vector6d wrench;
  Vector2d zmp;
  Polygon polygon;
  bool valid = false;
  unsigned failed = 0;
  bool corrected = false;
  double zmp_margin = 0.0;
  Vector2d capture_point;
  double capture_margin = 0.0;
  std::vector<std::pair<std::string, double>> track_errors;
  double damping = 0.0;
  double manipulability = 0.0;
  int high_rank = 0;
  std::vector<std::string> limited;
  Warm active;
  double track_scale = 1.0;
  std::vector<std::string> gave_way;
  bool demoted = false;
  bool held = false;
  std::string hold_reason;
};

// The joint-range rows of one try, in the order they were added, and the tilt row once bound.
struct ActiveSet {
  std::vector<std::pair<int, double>> limits;  // joint index -> the a it is held at
  std::vector<int> sides;                       // +1 upper, -1 lower (same order)
  std::vector<TiltRow> bounds;
  bool has(int j) const;
  void drop(const std::vector<int>& joints);
  Warm warm_start() const;  // sorted by joint
};

// The torques of a tick (torques.py generalized_forces): τ over all nv velocities, and the
// contacts' wrenches [f; n] at their sole frames in world axes (one row per contact).
struct Forces {
  VectorXd tau;
  Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> wrenches;
};

// The ZMP this near a sole counts as on it (torques.py SHARE_EPS), m.
constexpr double SHARE_EPS = 0.001;

class Solver {
 public:
  Solver(std::shared_ptr<const Model> model, JointSet joints);
  // The tracks and contacts of the ticks to come (one row stack for them).
  void set_problem(std::vector<std::shared_ptr<ContactTrack>> contacts,
                   std::vector<std::shared_ptr<Track>> tracks);
  Solution solve(double t, const VectorXd& q, const VectorXd& v, const Warm& active,
                 const SolverParams& params);
  // τ = M θ̈ + h − Σ J_cᵀ λ_c with the contacts of the problem carrying the rest (the split of
  // torques.py), at (q, v): after `solve` at the same state the kinematics, the contact
  // Jacobians and (for the θ̈ the check saw) the RNEA are the tick's own.
  Forces forces(const VectorXd& q, const VectorXd& v, const VectorXd& a);

 private:
  struct Box {
    VectorXd lo, hi, scale;
  };
  struct Support {
    Polygon polygon;
    double mu;
    Vector3d com, vcom;
  };
  struct Levels {
    VectorXd a;
    double damping = 0, manipulability = 0;
    int rank = 0;
    bool clipped = false;
    ActiveSet active;
    VectorXd start;  // where the least-norm solve started (strict_broken)
  };
  struct Try {
    Levels levels;
    Check check;
    unsigned failed = 0;
    bool corrected = false, rejected = false;
    double track_scale = 1.0;
    std::vector<std::string> gave_way;
    std::vector<std::string> broken;  // the strict constraints a breaks (strict_broken)
    bool demoted = false;
    bool valid() const { return !(check.failed & VALIDITY); }
    bool integrable() const { return broken.empty() && valid(); }
    bool ok() const { return integrable() && !rejected; }
  };
  struct Pass {
    VectorXd a;
    double k, w;
    int rank;
    std::optional<VectorXd> duals;
  };
  struct Extra {
    MatrixXd rows;
    VectorXd rhs;
  };
  struct Problem {
    const SolverParams* params;
    const VectorXd* q;
    const VectorXd* v;
    Box box;
    std::optional<TiltRow> tilt;
    bool demoted = false;  // the high tracks solved as tracks (tick.py Tick.demoted)
    bool has_chain = false;  // some joint is on an active contact's chain (chain_)
    Eigen::Index m_strict(const RowStack& st) const { return demoted ? st.m_contacts : st.m_strict; }
    Eigen::Index m_low(const RowStack& st) const { return st.m_low + st.m_strict - m_strict(st); }
  };

  VectorXd load_shares(const Vector6d& base_wrench);
  Box joint_box(const VectorXd& q, const VectorXd& v, const SolverParams& p) const;
  Try attempt(const Problem& pb, const VectorXd& rhs, const Warm& warm,
              const std::optional<Support>& support);
  std::optional<Try> fallback(const Problem& pb, const VectorXd& rhs, const Support& support,
                              Try first);
  std::vector<std::string> strict_broken(const Problem& pb, const VectorXd& rhs,
                                         const Levels& lv) const;
  VectorXd contact_acceleration(const Problem& pb, const VectorXd& rhs,
                                const VectorXd& start) const;
  Levels solve_levels(const Problem& pb, const VectorXd& rhs, ActiveSet& active,
                      const Extra* extra, const VectorXd& offset, std::vector<int> hinted);
  Pass levels(const Problem& pb, const VectorXd& rhs, const ActiveSet& active,
              const Extra* extra, const VectorXd& start);
  double contact_residual(const Problem& pb, const VectorXd& rhs, const VectorXd& a) const;
  // Whether a keeps the strict rows: each to 1e-6, or the contacts as they alone meet them
  // from start (to CONTACT_TOL, as strict_broken counts them) and the other strict rows to 1e-6.
  bool strict_held(const Problem& pb, const VectorXd& rhs, const VectorXd& a,
                   const VectorXd& start) const;
  bool add_limits(const VectorXd& a, const Box& box, ActiveSet& active, int per_pass = 3) const;
  Check check_of(const Problem& pb, const VectorXd& a, const Support& support);
  std::optional<std::pair<Levels, Check>> corrected(const Problem& pb, const VectorXd& rhs,
                                                    const Check& chk, const Support& support,
                                                    const ActiveSet& active);
  Levels correct(const Problem& pb, const VectorXd& rhs, const Check& chk,
                 const Support& support, ActiveSet active, unsigned rows_for);

  std::shared_ptr<const Model> model_;
  JointSet joints_;
  Kinematics kin_;
  int nv_;
  HullCache hull_;
  std::vector<std::shared_ptr<ContactTrack>> contacts_;
  std::vector<std::shared_ptr<Track>> tracks_;
  std::vector<long long> hull_key_;  // the contacts' keys (HullCache)
  std::unique_ptr<RowStack> stack_;
  std::vector<char> chain_;  // per joint: on an active contact's chain (Workspace.chain_mask)
  // The base rows of the mass matrix and of the bias forces at the tick's state (corrections).
  MatrixXd mass_rows_;
  Vector6d bias_;
  bool base_dynamics_done_ = false;
  MatrixXd level_jac_;  // the rows of a level pass with range, tilt or correction rows
  VectorXd level_rhs_;
};

}  // namespace robotd
