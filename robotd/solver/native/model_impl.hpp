// The Pinocchio model behind robotd::Model (only for kinematics.cpp and model.cpp).
#pragma once
#include <pinocchio/multibody.hpp>

#include "kinematics.hpp"

namespace robotd {
struct Model::Impl {
  pinocchio::Model model;
};
}  // namespace robotd
