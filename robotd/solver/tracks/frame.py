"""What every frame track shares: its rows of the frame's Jacobian, twist and drift."""

from __future__ import annotations

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.base import Track


class FrameTrack(Track):
    """A track on frame `frame_id` using rows `rows` of [linear; angular] (LOCAL_WORLD_ALIGNED)."""

    rows: slice | np.ndarray = slice(0, 6)

    def __init__(self, name: str, frame_id: int, trajectory=None, **kw):
        self.frame_id = frame_id
        super().__init__(name, trajectory, **kw)

    def compute_jacobian(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[0][self.rows]

    def compute_rate(self, kin: Kinematics) -> np.ndarray:
        return kin.twist(self.frame_id)[self.rows]

    def compute_drift(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[1][self.rows]

    def _fill_frame(self, kin: Kinematics, jac: np.ndarray, drift: np.ndarray) -> None:
        j, d = kin.frame(self.frame_id)
        jac[:] = j[self.rows]
        drift[:] = d[self.rows]
