#include "trajectory.hpp"

#include <algorithm>
#include <stdexcept>

namespace robotd {

Trajectory::Trajectory(VectorXd times, MatrixXd values, std::vector<MatrixXd> spline)
    : times_(std::move(times)), values_(std::move(values)), spline_(std::move(spline)) {
  if (times_.size() == 0 || values_.rows() != times_.size())
    throw std::invalid_argument("trajectory: one value row per keyframe time");
  if (!spline_.empty() && static_cast<Eigen::Index>(spline_.size()) != times_.size() - 1)
    throw std::invalid_argument("trajectory: one spline piece per interval");
}

bool Trajectory::is_constant_at(double t, double margin) const {
  return times_.size() == 1 || t - margin >= times_[times_.size() - 1] ||
         t + margin <= times_[0];
}

Sample Trajectory::sample(double t) const {
  const Eigen::Index n = times_.size(), dim = values_.cols();
  if (t <= times_[0] || t >= times_[n - 1]) {
    Sample s;
    s.value = t <= times_[0] ? values_.row(0).transpose() : values_.row(n - 1).transpose();
    s.velocity = VectorXd::Zero(dim);
    s.acceleration = VectorXd::Zero(dim);
    s.moving = false;
    return s;
  }
  // bisect_right(times, t) - 1
  const double* begin = times_.data();
  Eigen::Index i = (std::upper_bound(begin, begin + n, t) - begin) - 1;
  Sample s;
  if (!spline_.empty()) {
    double h = t - times_[i], h2 = h * h, h3 = h2 * h;
    Eigen::Matrix<double, 3, 6> powers;
    powers << 1.0, h, h2, h3, h3 * h, h3 * h2,  //
        0.0, 1.0, 2 * h, 3 * h2, 4 * h3, 5 * h3 * h,  //
        0.0, 0.0, 2.0, 6 * h, 12 * h2, 20 * h3;
    MatrixXd out = powers * spline_[i];
    s.value = out.row(0).transpose();
    s.velocity = out.row(1).transpose();
    s.acceleration = out.row(2).transpose();
    return s;
  }
  double t0 = times_[i], h = times_[i + 1] - t0, u = (t - t0) / h;
  VectorXd dx = (values_.row(i + 1) - values_.row(i)).transpose();
  s.value = values_.row(i).transpose() + (u * u * u * (10 - 15 * u + 6 * u * u)) * dx;
  s.velocity = (30 * u * u * (1 - u) * (1 - u) / h) * dx;
  s.acceleration = (60 * u * (1 - u) * (1 - 2 * u) / (h * h)) * dx;
  return s;
}

}  // namespace robotd
