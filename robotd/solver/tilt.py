"""The base's tilt limit: a free-floating robot's base link (pelvis, trunk) never leans further
than `max_tilt` from upright, a strict inequality like the joint ranges.

The tilt φ is the angle between the base's z axis u and world z. About n = (e_z × u)/|e_z × u|
it grows at φ̇ = n · ω and accelerates at φ̈ = n · ω̇ (ω in the world frame; n's own turning
is left out, it is second order), and ω̇_world = R ω̇_base for the free-flyer's local angular
acceleration, so φ̈ is one row on the base's three angular columns. As a joint brakes toward its
range bound in `joint_box`, the tilt rate next tick must still let it stop at the limit braking
at `brake_acceleration`: φ̈ ≤ hi. When the levels ask for more, the row φ̈ = hi joins the strict
levels with the joint-range rows. A base already past the limit is held there, not pulled back.
Without it the fast rock's correction pitched the OP3's trunk 43° to steer the capture point
back, and a hand pulled at an unreachable target leaned human34 over toward it.
"""

from __future__ import annotations

import math

import numpy as np

from robotd.solver.kinematics import Kinematics


def tilt_row(kin: Kinematics, v: np.ndarray, max_tilt: float, brake: float, amax: float,
             dt: float) -> tuple[np.ndarray, float] | None:
    """(row r of φ̈ = r θ̈, the largest φ̈ allowed), or None while the base is less than half
    the limit from upright (the row cannot bind there within a tick)."""
    rot = kin.data.oMi[1].rotation
    cos_phi = min(max(float(rot[2, 2]), -1.0), 1.0)
    phi = math.acos(cos_phi)
    if phi < 0.5 * max_tilt:
        return None
    u = rot[:, 2]
    axis = np.array([-u[1], u[0], 0.0]) / math.hypot(u[0], u[1])  # e_z × u, normalised
    row = np.zeros(len(v))
    row[3:6] = axis @ rot  # n · (R ω̇_local)
    rate = float(row[3:6] @ v[3:6])
    room = max(max_tilt - phi, 0.0)
    bdt = brake * dt
    v_lim = math.sqrt(2.0 * brake * room + bdt * bdt) - bdt
    hi = max(min((v_lim - rate) / dt, amax), -amax)
    return row, hi
