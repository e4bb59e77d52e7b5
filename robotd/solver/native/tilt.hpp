// The base's tilt limit as a strict inequality row (mirrors tilt.py).
#pragma once
#include <optional>

#include "kinematics.hpp"

namespace robotd {

struct TiltRow {
  VectorXd row;  // phi_ddot = row . a
  double hi;     // the largest phi_ddot allowed
};

// None while the base is less than half the limit from upright.
std::optional<TiltRow> tilt_row(const Kinematics& kin, const VectorXd& v, double max_tilt,
                                double brake, double amax, double dt);

}  // namespace robotd
