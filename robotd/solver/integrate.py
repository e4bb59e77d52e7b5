"""The integration step the daemon and `robotd generate` both call."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robotd.solver.tick import CLAMP_TOL
from robotd.solver.tracks.contact import ContactTrack
from robotd.solver.workspace import Workspace


class Step(NamedTuple):
    """The state after one integration step."""

    q: np.ndarray
    v: np.ndarray
    clamped: np.ndarray  # per joint: clamped to its range this step


def integrate(ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float,
              contacts: Sequence[ContactTrack] = ()) -> Step:
    """Semi-implicit Euler on the configuration manifold: v ← v + θ̈ dt, q ← q ⊕ v dt (the base on
    SE(3) through pin.integrate); each joint clamped to its configured range, its velocity
    zeroed where clamped (by more than `CLAMP_TOL`: rounding at a bound is not a clamp); the
    active `contacts` then put back on their anchors within the ranges (`ContactProjection`:
    the step's O(dt³) remainder)."""
    v_new = v + a * dt
    q_new = pin.integrate(ws.model, q, v_new * dt)
    qj = q_new[ws.idx_q]
    outside = (qj > ws.upper) | (qj < ws.lower)
    if outside.any():
        q_new[ws.idx_q] = np.clip(qj, ws.lower, ws.upper)
        # Rounding past a bound the solve brought the joint to rest at is no clamp.
        clamped = (qj > ws.upper + CLAMP_TOL) | (qj < ws.lower - CLAMP_TOL)
        v_new[ws.idx_v[clamped]] = 0.0
    else:
        clamped = outside
    return Step(ws.projection(q_new, contacts), v_new, clamped)
