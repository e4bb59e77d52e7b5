"""The joints' range and speed limits: a box lo ≤ θ̈ ≤ hi per joint, and the rows that hold a
joint at a bound of it once the active set (`robotd.solver.active_set`) takes the joint in."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from robotd.solver.levels import LevelRows

if TYPE_CHECKING:
    from robotd.solver.params import SolverParams


class JointBox(NamedTuple):
    """Per joint, the interval of θ̈ a tick allows, and the column scaling of the solve."""

    lo: np.ndarray  # per joint (joint order)
    hi: np.ndarray
    scale: np.ndarray  # per velocity (nv): θ̈ = D x, D = diag(scale)


class JointRange:
    """The range [lower, upper] and speed limit of every joint, as bounds on θ̈ (`box`)."""

    def __init__(self, nv: int, idx_q: np.ndarray, idx_v: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, max_velocity: np.ndarray):
        self.idx_v = idx_v
        self.lower, self.upper = lower, upper
        n = len(idx_q)
        # Both bounds of every joint at once: distance sign · (bound − q) for [upper; lower].
        self.idx_q2 = np.concatenate([idx_q, idx_q])
        self.idx_v2 = np.concatenate([idx_v, idx_v])
        self.bound2 = np.concatenate([upper, lower])
        self.sign2 = np.concatenate([np.ones(n), -np.ones(n)])
        self.vmax2 = np.concatenate([max_velocity, max_velocity])
        self.eye_rows = np.eye(nv)[idx_v]  # row i: θ̈ of joint i
        self.ones_v = np.ones(nv)
        self.ones_v.flags.writeable = False
        self._zone: tuple[float, np.ndarray] | None = None

    def zone(self, zone: float) -> np.ndarray:
        """Per joint, the width of the zone before a bound where its weight falls (at most a
        quarter of its range)."""
        if self._zone is None or self._zone[0] != zone:
            self._zone = (zone, np.minimum(zone, 0.25 * (self.upper - self.lower)))
        return self._zone[1]

    def box(self, q: np.ndarray, v: np.ndarray, params: SolverParams) -> JointBox:
        """Per-joint interval [lo, hi] of θ̈ that keeps each joint inside what it can do, and the
        column scaling of the solve (θ̈ = D x).

        The interval:
        - its velocity next tick stays within what still lets it stop at its range bound
          braking at `brake_acceleration`, counting the tick's own travel
          (v'² = 2 b (d − v' dt)), so it never passes the bound: the ranges are parameters of
          the solve, not only a clamp afterwards;
        - within its speed limit `max_velocity` (default: the servo's no-load speed);
        - |θ̈| ≤ `max_acceleration`.
        When these cannot all hold (already too fast near a bound), the acceleration limit wins.

        The scaling: 1 for the base and for joints away from their bounds, falling smoothly to
        `limit_scale_min` over the last `limit_zone` rad before a bound. The minimum-norm
        solutions then move a joint less the nearer it is to its bound, so reaching a bound is
        gradual instead of a switch (Chan & Dubey's joint-limit weighting)."""
        dt, amax, brake = params.dt, params.max_acceleration, params.brake_acceleration
        n = len(self.idx_v)
        dist = self.bound2 - q[self.idx_q2]
        dist *= self.sign2  # [to upper; to lower], negative when past
        np.maximum(dist, 0.0, out=dist)
        bdt = brake * dt
        v_lim = np.sqrt(dist * (2.0 * brake) + bdt * bdt)
        v_lim -= bdt
        np.minimum(v_lim, self.vmax2, out=v_lim)
        v_lim *= self.sign2
        v_lim -= v[self.idx_v2]
        v_lim *= 1.0 / dt  # [hi; lo] before the acceleration limit
        hi = np.minimum(v_lim[:n], amax)
        lo = np.maximum(v_lim[n:], -amax)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        near = np.minimum(dist[:n], dist[n:])
        s = near / self.zone(params.limit_zone)
        if min(s.tolist(), default=1.0) >= 1.0:
            return JointBox(lo, hi, self.ones_v)
        np.minimum(s, 1.0, out=s)  # ≥ 0 already
        smin = params.limit_scale_min
        scale = self.ones_v.copy()
        scale[self.idx_v] = smin + (1.0 - smin) * s * s * (3.0 - 2.0 * s)
        return JointBox(lo, hi, scale)

    def rows(self, held: Mapping[int, float]) -> LevelRows:
        """θ̈_j = b_j for the joints held (joint index → b), in their order."""
        return LevelRows(self.eye_rows[list(held)], np.fromiter(held.values(), float, len(held)))
