"""Putting the active contacts back on their anchors after a step (one Gauss–Newton step).

The contact rows hold each sole where it is anchored to the integrator's order: their model of
the step, x' − x = J v' dt + ½ J̇v dt², leaves an O(dt³) remainder, which a fast motion at a low
rate makes a fraction of a millimetre (a pelvis sent 0.3 m in 0.2 s at 50 Hz: 0.58 mm). The next
tick's rows take it back, but the state between ticks, the one streamed to the servos, carries
it. After the integrator's step (and its clamp) the configuration is therefore corrected by the
least-squares joint motion that brings every active contact frame onto its anchor,

    δ = Jᵀ U diag(1 / max(σᵢ², WEAK²)) Uᵀ e,   q ← q ⊕ δ,

with e the stacked errors [p_ref − p; log₃(R_ref Rᵀ)], J the contacts' stacked Jacobians
(LOCAL_WORLD_ALIGNED), both at the integrated q, and J Jᵀ = U diag(σᵢ²) Uᵀ. Along a direction the
joints move the soles by σ ≥ WEAK per radian the step is exact, and leaves O(|e|²): micrometres.
Along a weaker one (a knee near straight cannot put a sole lower; a Poppy's roll-less ankles)
it moves σ / WEAK² per unit of error, never more than 1 / WEAK, and the rest stays for the rows:
an exact step there would swing the legs far for a few micrometres, a motion no tick planned.
A joint the step would take out of its range is held and the step solved again without it.
The velocity is left as integrated: the rows' own feedback (K_d = 1/dt) takes its share of the
remainder in the next tick.

A step that leaves every contact within `TOLERANCE` (5 µm, and 50 µrad: a 10 cm sole's corner
moves 5 µm) is left as it is. The shipped motions at their configured rates stay below that on
all but a few ticks, so most ticks pay only the check, one forward kinematics pass.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robotd.solver.kinematics import LWA
from robotd.solver.tracks.contact import ContactTrack

TOLERANCE = 5e-6  # m: a contact this close to its anchor (and within ROTATION_TOLERANCE) stays
ROTATION_TOLERANCE = 5e-5  # rad
WEAK = 0.02  # m/rad: a direction the joints move the soles less than this per radian is damped
MAX_LOCKS = 3  # times the step is solved again without the joints it would take out of range


class ContactProjection:
    """The projection of configurations onto a robot's active contacts, with its own Pinocchio
    data (the tick's kinematics are left as the solve computed them). It never takes a joint
    out of its range [lower, upper] (joint order; `idx_q`, `idx_v` its coordinates)."""

    def __init__(self, model: pin.Model, idx_q: np.ndarray, idx_v: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray):
        self.model = model
        self._data = model.createData()
        self._idx_q, self._idx_v = idx_q, idx_v
        self._lower, self._upper = lower, upper
        # |H − H_ref| scaled by this is at most 1 within the tolerances (a rotation by θ moves
        # no element of its matrix by more than θ)
        self._scale = np.zeros((4, 4))
        self._scale[:3, :3] = 1.0 / ROTATION_TOLERANCE
        self._scale[:3, 3] = 1.0 / TOLERANCE
        self._anchors: tuple[tuple[ContactTrack, ...], np.ndarray] = ((), np.zeros((0, 4, 4)))

    def errors(self, q: np.ndarray, contacts: Sequence[ContactTrack]) -> np.ndarray:
        """The stacked errors e (6 per contact: position [m], rotation [rad]) at `q`."""
        pin.forwardKinematics(self.model, self._data, q)
        return self._errors(contacts)

    def _errors(self, contacts: Sequence[ContactTrack]) -> np.ndarray:
        """The stacked errors at the joint placements already in this object's data."""
        model, data = self.model, self._data
        e = np.empty(6 * len(contacts))
        for k, c in enumerate(contacts):
            m = pin.updateFramePlacement(model, data, c.frame_id)
            e[6 * k:6 * k + 3] = c.reference.translation - m.translation
            e[6 * k + 3:6 * k + 6] = pin.log3(c.reference.rotation @ m.rotation.T)
        return e

    def _within(self, q: np.ndarray, contacts: Sequence[ContactTrack]) -> bool:
        """Whether every contact frame is within the tolerances of its anchor at `q` (the
        cheap check: one forward kinematics pass and a comparison of the placements)."""
        model, data = self.model, self._data
        pin.forwardKinematics(model, data, q)
        placed = np.array([pin.updateFramePlacement(model, data, c.frame_id).homogeneous
                           for c in contacts])
        held, anchors = self._anchors  # a contact's anchor is fixed: a new one is a new track
        if len(held) != len(contacts) or any(
                a is not b for a, b in zip(held, contacts, strict=True)):
            anchors = np.array([c.reference.homogeneous for c in contacts])
            self._anchors = (tuple(contacts), anchors)  # held: no new track takes their ids
        return bool(np.abs((placed - anchors) * self._scale).max() <= 1.0)

    def __call__(self, q: np.ndarray, contacts: Sequence[ContactTrack]) -> np.ndarray:
        """`q` moved by one damped Gauss–Newton step onto the contacts' anchors (`q` itself
        when there are none, or every one is within the tolerances). A joint the step would
        take out of its range is held where it is and the step solved again without it
        (`MAX_LOCKS` times at most; then `q` is left as it is, for the rows)."""
        if not contacts or self._within(q, contacts):
            return q
        e = self._errors(contacts)  # `_within` placed the joints at q
        model, data = self.model, self._data
        pin.computeJointJacobians(model, data, q)
        jac = np.vstack([pin.getFrameJacobian(model, data, c.frame_id, LWA) for c in contacts])
        for _ in range(MAX_LOCKS + 1):
            out = pin.integrate(model, q, jac.T @ _damped_solve(jac @ jac.T, e))
            qj = out[self._idx_q]
            outside = (qj > self._upper) | (qj < self._lower)
            if not outside.any():
                return out
            jac[:, self._idx_v[outside]] = 0.0
        return q


def _damped_solve(gram: np.ndarray, e: np.ndarray) -> np.ndarray:
    """x with Jᵀx the selectively damped least-squares step for e: along each singular direction
    of J (σ² the eigenvalues of the Gram matrix J Jᵀ), σ ≥ `WEAK` exactly, σ < `WEAK` damped by
    λ(σ)² = WEAK² − σ² (so Jᵀx moves σ / WEAK² per unit of error there, never more than
    1 / WEAK, and nothing where σ = 0)."""
    s2, u = np.linalg.eigh(gram)
    s2 = np.maximum(s2, 0.0)
    weak = WEAK * WEAK
    return u @ ((u.T @ e) / np.maximum(s2, weak))
