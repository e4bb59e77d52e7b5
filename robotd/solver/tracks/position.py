"""Position of a frame's origin in the world."""

from __future__ import annotations

import math

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.frame import FrameTrack


class FramePositionTrack(FrameTrack):
    dim = 3
    rows = slice(0, 3)

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self.frame_id).translation

    def row(self, kin: Kinematics, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """The generic row, written out (hands and feet: on every tick)."""
        jac, twist, drift = kin.frame(self.frame_id)
        target = self.target(t)
        error = target.value - kin.data.oMf[self.frame_id].translation
        sq = float(error @ error)
        return jac[:3], self.feedback(target, twist[:3], error, sq, drift[:3]), math.sqrt(sq)
