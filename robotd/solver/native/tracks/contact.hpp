// A contact: the sole frame held at its reference pose, six strict rows (tracks/contact.py).
#pragma once
#include "tracks/frame.hpp"

namespace robotd {

class ContactTrack : public FrameTrack {
 public:
  Vector3d ref_p;
  Matrix3d ref_r;
  double mu = 1.0;
  long long key = 0;             // identity of the Python contact, for the hull cache
  Eigen::MatrixXd corners_h;     // 4 x K homogeneous sole corners in the sole frame
  // The torques' contact split (torques.py ContactSplit): inverse weights of [f; n] before the
  // load shares, and the sole's edges in the sole frame (inward normal x, y, offset) per row.
  Vector6d split_winv = Vector6d::Ones();
  Eigen::Matrix<double, Eigen::Dynamic, 3> split_edges;

  std::optional<Feed> fill(Kinematics& kin, double, RowsRef jac, VecRef error,
                           VecRef drift) override {
    fill_frame(kin, jac, drift, 0, 6);
    Placement m = kin.placement(frame_id);
    error.head<3>() = ref_p - m.translation;
    error.tail<3>() = log3(ref_r * m.rotation.transpose());
    return std::nullopt;
  }
};

}  // namespace robotd
