// What every frame track shares: rows of its frame's Jacobian and drift (tracks/frame.py).
#pragma once
#include "tracks/base.hpp"

namespace robotd {

class FrameTrack : public Track {
 public:
  int frame_id = 0;

 protected:
  // Rows [first, first + count) of [linear; angular] (LOCAL_WORLD_ALIGNED).
  void fill_frame(Kinematics& kin, RowsRef jac, VecRef drift, int first, int count) {
    const FrameKinematics& fk = kin.frame(frame_id);
    jac = fk.jacobian.middleRows(first, count);
    drift = fk.drift.segment(first, count);
  }
};

}  // namespace robotd
