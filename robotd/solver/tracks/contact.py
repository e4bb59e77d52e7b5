"""A contact: the sole frame held at the pose it had when the contact became active (6 rows).
The error it reports is the drift of the sole frame's position, |p_ref − p| [m]."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robotd.model.robot import Contact
from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.base import Gains
from robotd.solver.tracks.frame import FrameTrack
from robotd.solver.trajectory import Sample


class ContactTrack(FrameTrack):
    """Strict (high-priority) row: 6D acceleration = feedback toward the fixed pose."""

    dim = 6
    kind = "contact"
    max_error = 0.01  # m and rad: a drifted foot is pulled back gently
    report_rows = (0, 3)  # the drift of the sole frame's position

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
