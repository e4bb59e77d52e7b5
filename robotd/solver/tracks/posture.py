"""Joint angles toward a posture (the level that keeps a redundant body from wandering)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.base import Track
from robotd.solver.trajectory import Trajectory


class PostureTrack(Track):
    """Targets: one angle per listed joint (absolute, or offsets when `relative`)."""

    def __init__(self, name: str, idx_q: Sequence[int], idx_v: Sequence[int], nv: int,
                 trajectory: Trajectory | None = None, **kw):
        self.idx_q = np.asarray(idx_q, dtype=int)
        self.idx_v = np.asarray(idx_v, dtype=int)
        self.dim = len(self.idx_q)
        self._jac = np.zeros((self.dim, nv))
        self._jac[np.arange(self.dim), self.idx_v] = 1.0
        self._drift = np.zeros(self.dim)
        super().__init__(name, trajectory, **kw)

    max_error = 0.5  # rad, per joint

    def clip_error(self, error: np.ndarray) -> np.ndarray:
        limit = self.max_error
        return np.minimum(np.maximum(error, -limit), limit)

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.q[self.idx_q]

    def compute_jacobian(self, kin: Kinematics) -> np.ndarray:
        return self._jac

    def compute_rate(self, kin: Kinematics) -> np.ndarray:
        return kin.v[self.idx_v]

    def compute_drift(self, kin: Kinematics) -> np.ndarray:
        return self._drift

    def row(self, kin: Kinematics, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """The generic row, written out (no drift: the Jacobian is constant)."""
        target = self.target(t)
        error = target.value - kin.q[self.idx_q]
        sq = float(error @ error)
        return self._jac, self.feedback(target, kin.v[self.idx_v], error, sq), math.sqrt(sq)
