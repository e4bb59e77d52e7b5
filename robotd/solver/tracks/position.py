"""Position of a frame's origin in the world."""

from __future__ import annotations

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.frame import FrameTrack


class FramePositionTrack(FrameTrack):
    dim = 3
    rows = slice(0, 3)

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self.frame_id).translation
