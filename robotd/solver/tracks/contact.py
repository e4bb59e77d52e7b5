"""A contact: the sole frame held at the pose it had when the contact became active (6 rows)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robotd.model.robot import Contact
from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.base import Gains, Track
from robotd.solver.trajectory import Sample


class ContactTrack(Track):
    """Strict (high-priority) row: 6D acceleration = feedback toward the fixed pose."""

    dim = 6
    max_error = 0.01  # m and rad: a drifted foot is pulled back gently

    def __init__(self, contact: Contact, reference: pin.SE3, gains: Gains):
        self.contact = contact
        self.frame_id = contact.frame_id
        self.reference = reference
        super().__init__(contact.name, None, priority="high", gains=gains, relative=False)
        self._still = Sample(reference, np.zeros(6), np.zeros(6))

    @classmethod
    def at_current_pose(cls, contact: Contact, kin: Kinematics, gains: Gains) -> ContactTrack:
        return cls(contact, pin.SE3(kin.placement(contact.frame_id)), gains)

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self.frame_id).homogeneous

    def compute_jacobian(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[0]

    def compute_rate(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[1]

    def compute_drift(self, kin: Kinematics) -> np.ndarray:
        return kin.frame(self.frame_id)[2]

    def clip_error(self, error: np.ndarray) -> np.ndarray:
        return np.concatenate([Track.clip_error(self, error[:3]),
                               Track.clip_error(self, error[3:])])

    def target(self, t: float) -> Sample:
        return self._still

    def compute_error(self, kin: Kinematics, target: Sample) -> np.ndarray:
        m = kin.placement(self.frame_id)
        ref = self.reference
        return np.concatenate([ref.translation - m.translation,
                               pin.log3(ref.rotation @ m.rotation.T)])
