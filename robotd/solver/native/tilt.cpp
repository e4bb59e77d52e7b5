#include "tilt.hpp"

#include <algorithm>
#include <cmath>

namespace robotd {

std::optional<TiltRow> tilt_row(const Kinematics& kin, const VectorXd& v, double max_tilt,
                                double brake, double amax, double dt) {
  const Matrix3d rot = kin.joint_placement(1).rotation;
  double cos_phi = std::min(std::max(rot(2, 2), -1.0), 1.0);
  double phi = std::acos(cos_phi);
  if (phi < 0.5 * max_tilt) return std::nullopt;
  Vector3d u = rot.col(2);
  double norm = std::hypot(u[0], u[1]);
  Vector3d axis(-u[1] / norm, u[0] / norm, 0.0);
  TiltRow out;
  out.row = VectorXd::Zero(v.size());
  out.row.segment<3>(3) = rot.transpose() * axis;  // axis @ rot
  double rate = out.row.segment<3>(3).dot(v.segment<3>(3));
  double room = std::max(max_tilt - phi, 0.0);
  double bdt = brake * dt;
  double v_lim = std::sqrt(2.0 * brake * room + bdt * bdt) - bdt;
  out.hi = std::max(std::min((v_lim - rate) / dt, amax), -amax);
  return out;
}

}  // namespace robotd
