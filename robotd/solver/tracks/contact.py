"""A contact: the sole frame held at the pose it had when the contact became active (6 rows)."""

from __future__ import annotations

import math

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
    max_error = 0.01  # m and rad: a drifted foot is pulled back gently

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

    def row(self, kin: Kinematics, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """The generic row; its third value is the drift of the contact, |p_ref − p| of the sole
        frame [m], rather than the 6D error's norm."""
        jac, twist, drift = kin.frame(self.frame_id)
        error = self.compute_error(kin, self._still)
        rhs = self.feedback(self._still, twist, error, float(error @ error), drift)
        dp = error[:3]
        return jac, rhs, math.sqrt(float(dp @ dp))

    def clip_error(self, error: np.ndarray) -> np.ndarray:
        out = error.copy()
        limit2 = self.max_error * self.max_error
        for part in (slice(0, 3), slice(3, 6)):
            sq = float(error[part] @ error[part])
            if sq > limit2:
                out[part] *= self.max_error / np.sqrt(sq)
        return out

    def target(self, t: float) -> Sample:
        return self._still

    def compute_error(self, kin: Kinematics, target: Sample) -> np.ndarray:
        m = kin.placement(self.frame_id)
        out = np.empty(6)
        out[:3] = self._ref_p - m.translation
        out[3:] = pin.log3(self._ref_r @ m.rotation.T)
        return out
