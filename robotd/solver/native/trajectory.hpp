// Target trajectories from keyframes (mirrors trajectory.py): quintic blends, or the quintic
// B-spline's per-interval Taylor coefficients (made by the Python Trajectory), held outside.
#pragma once
#include <vector>

#include <Eigen/Dense>

namespace robotd {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Sample {
  VectorXd value;
  VectorXd velocity;
  VectorXd acceleration;
  bool moving = true;  // false: velocity and acceleration are zero
};

class Trajectory {
 public:
  Trajectory() = default;
  // times (n), values (n x dim), spline: per interval the 6 x dim Taylor coefficients at its
  // start (empty: quintic blends).
  Trajectory(VectorXd times, MatrixXd values, std::vector<MatrixXd> spline);
  Sample sample(double t) const;
  bool is_constant_at(double t, double margin = 0.0) const;

 private:
  VectorXd times_;
  MatrixXd values_;
  std::vector<MatrixXd> spline_;
};

}  // namespace robotd
