"""A contact: the sole frame held at the pose it had when the contact became active (6 rows).
The error it reports is the drift of the sole frame's position, |p_ref − p| [m]."""

from __future__ import annotations

from types import ModuleType

import numpy as np
import pinocchio as pin

from robotd.model.robot import Contact
from robotd.solver.kinematics import Kinematics
from robotd.solver.rows import RowStack
from robotd.solver.split import ContactSplit
from robotd.solver.tracks.base import Gains
from robotd.solver.tracks.frame import FrameTrack
from robotd.solver.tracks.kind import NativeMirror, TrackKind
from robotd.solver.trajectory import Sample


class ContactTrack(FrameTrack):
    """Strict (high-priority) row: 6D acceleration = feedback toward the fixed pose."""

    dim = 6
    kind = "contact"
    max_error = 0.01  # m and rad: a drifted foot is pulled back gently
    report_rows = (0, 3)  # the drift of the sole frame's position
    # With K_d = 1/dt and K_p = 1/dt² for the tick's step dt (`RowStack.for_step`: at least
    # those, the configured gains when stiffer), J θ̈ = K_p e − K_d J v − ½ J̇v puts the sole
    # where it was anchored after the integrator's step v' = v + θ̈ dt, q' = q ⊕ v' dt, to
    # O(dt³): x' − x = J v' dt + ½ J̇v dt² = K_p e dt² (the continuous-time row, − J̇v, leaves
    # −½ J̇v dt² a tick, always the same way while the body turns: a sole creeps). `gains` are
    # the configured ones.
    drift_scale = 0.5

    def __init__(self, contact: Contact, reference: pin.SE3, gains: Gains):
        self.contact = contact
        self.reference = reference
        super().__init__(contact.name, contact.frame_id, None, priority="high", gains=gains,
                         relative=False)
        self._still = Sample(reference, np.zeros(6), np.zeros(6), moving=False)
        self._ref_p = reference.translation.copy()
        self._ref_r = reference.rotation.copy()

    @classmethod
    def at_current_pose(cls, contact: Contact, kin: Kinematics, gains: Gains) -> ContactTrack:
        return cls(contact, pin.SE3(kin.placement(contact.frame_id)), gains)

    def row(self, kin: Kinematics, t: float, dt: float | None = None
            ) -> tuple[np.ndarray, np.ndarray, float]:
        """(J, r̈_ref − J̇v, |drift|) of this contact alone, as the solve stacks it for a step
        of `dt` (its gains at least 1/dt², 1/dt); the configured gains when None."""
        stack = RowStack(kin.model.nv, [self], [])
        if dt is not None:
            stack.for_step(dt)
        jac, rhs, errors = stack.assemble(kin, t, kin.v, weighted=False)
        return jac, rhs, errors[self.name]

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self.frame_id).homogeneous

    def clip_groups(self) -> list[tuple[int, int, float]]:
        """Position and orientation are pulled back separately (each at most `max_error`)."""
        return [(0, 3, self.max_error), (3, 6, self.max_error)]

    def fill(self, kin: Kinematics, t: float, jac: np.ndarray, error: np.ndarray,
             drift: np.ndarray) -> Sample | None:
        """The generic fill, written out (every tick, for every contact)."""
        self._fill_frame(kin, jac, drift)
        m = kin.data.oMf[self.frame_id]
        np.subtract(self._ref_p, m.translation, out=error[:3])
        error[3:] = pin.log3(self._ref_r @ m.rotation.T)
        return None

    def target(self, t: float) -> Sample:
        return self._still

    def compute_error(self, kin: Kinematics, target: Sample) -> np.ndarray:
        m = kin.placement(self.frame_id)
        out = np.empty(6)
        out[:3] = self._ref_p - m.translation
        out[3:] = pin.log3(self._ref_r @ m.rotation.T)
        return out


def _mirror(track: ContactTrack, native: ModuleType, nv: int):
    out = native.ContactTrack()
    out.frame_id = track.frame_id
    out.ref_p = np.asarray(track._ref_p, dtype=float)
    out.ref_r = np.asarray(track._ref_r, dtype=float)
    out.mu = float(track.contact.mu)
    out.key = id(track.contact)
    out.corners_h = np.asarray(track.contact.corners_h, dtype=float)
    split = ContactSplit([track])
    out.split_winv = split.winv
    out.split_edges = np.array(split.edges[0], dtype=float).reshape(-1, 3)
    return out


# Not written in choreographies: robotd holds the active contacts' soles (Motion).
KINDS = (TrackKind("contact", ContactTrack, NativeMirror("ContactTrack", "contact.hpp", _mirror),
                   dim=6, components=("m",) * 6, units=""),)
