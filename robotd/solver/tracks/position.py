"""Position of a frame's origin in the world."""

from __future__ import annotations

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.base import Track


class FramePositionTrack(Track):
    dim = 3

    def __init__(self, name: str, frame_id: int, trajectory=None, **kw):
        self.frame_id = frame_id
        super().__init__(name, trajectory, **kw)

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self.frame_id).translation

    def compute_jacobian(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[0][:3]

    def compute_rate(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[1][:3]

    def compute_drift(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[2][:3]
