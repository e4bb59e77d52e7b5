"""The base's tilt limit: a free-floating robot's base link (pelvis, trunk) never leans further
than `max_tilt` from upright, a strict inequality like the joint ranges.

The tilt φ is the angle between the base's z axis u and world z. About n = (e_z × u)/|e_z × u|
it grows at φ̇ = n · ω and accelerates at φ̈ = n · ω̇ (ω in the world frame; n's own turning
is left out, it is second order), and ω̇_world = R ω̇_base for the free-flyer's local angular
acceleration, so φ̈ is one row on the base's three angular columns. As a joint brakes toward its
range bound (`JointRange.box`), the tilt rate next tick must still let it stop at the limit
braking at `brake_acceleration`: φ̈ ≤ hi. When the levels ask for more, the row φ̈ = hi joins
the strict levels with the joint-range rows. A base already past the limit is held there, not
pulled back. Without it the fast rock's correction pitched the OP3's trunk 43° to steer the
capture point back, and a hand pulled at an unreachable target leaned human34 over toward it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.levels import LevelRows

if TYPE_CHECKING:
    from robotd.solver.params import SolverParams


class TiltRow(NamedTuple):
    """φ̈ = row · θ̈ ≤ hi: the tilt limit of one tick."""

    row: np.ndarray  # nv
    hi: float  # the largest φ̈ allowed

    def binds(self, a: np.ndarray) -> bool:
        """θ̈ `a` tilts the base faster than allowed."""
        return float(self.row @ a) > self.hi + 1e-9

    def rows(self) -> LevelRows:
        """The row φ̈ = hi that holds the base at the limit."""
        return LevelRows(np.array([self.row]), np.array([self.hi]))


class BaseTilt:
    """The tilt limit of a free-floating base (`params.max_tilt`; None: no limit)."""

    def __init__(self, nv: int):
        self.nv = nv

    def row(self, kin: Kinematics, v: np.ndarray, params: SolverParams) -> TiltRow | None:
        """This tick's limit, or None without a limit or while the base is less than half of
        it from upright (the row cannot bind there within a tick)."""
        max_tilt = params.max_tilt
        if max_tilt is None:
            return None
        rot = kin.data.oMi[1].rotation
        cos_phi = min(max(float(rot[2, 2]), -1.0), 1.0)
        phi = math.acos(cos_phi)
        if phi < 0.5 * max_tilt:
            return None
        brake, amax, dt = params.brake_acceleration, params.max_acceleration, params.dt
        u = rot[:, 2]
        axis = np.array([-u[1], u[0], 0.0]) / math.hypot(u[0], u[1])  # e_z × u, normalised
        row = np.zeros(self.nv)
        row[3:6] = axis @ rot  # n · (R ω̇_local)
        rate = float(row[3:6] @ v[3:6])
        room = max(max_tilt - phi, 0.0)
        bdt = brake * dt
        v_lim = math.sqrt(2.0 * brake * room + bdt * bdt) - bdt
        hi = max(min((v_lim - rate) / dt, amax), -amax)
        return TiltRow(row, hi)
