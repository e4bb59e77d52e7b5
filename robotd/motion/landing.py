"""A contact made with its sole just off the floor is brought onto the floor (`Landing`).

A contact is held where its frame is when it becomes active. A swing foot that the balance held
a few millimetres up, or a little tilted, in the ticks before its contact event would then be
held there for the whole stance: the plan stands on a sole in the air, while the real foot lands
flat on the floor, so the whole body stands tilted against the plan (a Poppy's 6.8 mm, 0.025 rad
landing tipped it over in the next step in MuJoCo). Instead, the anchor of a contact made within
`REACH` of the floor goes from where the sole is to the same place and heading on the floor,
level, over a short minimum-jerk path (`anchor`): the contact rows follow it exactly, as they
hold a still anchor. A contact made further away (a hand on a table, a foot on a step) is not
a landing on the floor: it is held where it is, as before.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robotd.model.robot import Contact
from robotd.solver import Trajectory

ON_FLOOR = 5e-4  # m: a sole this close to the floor …
LEVEL = 5e-3  # rad: … and this close to level is on it already
REACH = 0.02  # m: a sole further above or below the floor is not landing on it …
MAX_TILT = 0.2  # rad: … nor one tilted further
SPEED = 0.03  # m/s: the anchor's mean speed onto the floor …
TURN = 0.2  # rad/s: … and its mean turn to level
MIN_TIME = 0.1  # s: the shortest settling
_BLEND = Trajectory(np.array([0.0, 1.0]), np.array([[0.0], [1.0]]))  # 0 → 1, minimum jerk


@dataclass(frozen=True)
class Landing:
    """A contact's anchor on its way from `start` (the sole where the contact was made) to
    `floor` (that point and heading on the floor, level) between `t0` and `t0 + duration`."""

    contact: Contact
    start: pin.SE3
    floor: pin.SE3
    t0: float  # s of choreography time
    duration: float  # s

    @classmethod
    def of(cls, contact: Contact, placement: pin.SE3, t: float, ground_z: float
           ) -> Landing | None:
        """The landing of a contact made at `placement` at time `t`, or None when the sole is
        on the floor already or too far from it to be landing on it."""
        normal = placement.rotation[:, 2]
        tilt = float(np.arccos(np.clip(normal[2], -1.0, 1.0)))
        gap = float(placement.translation[2] - ground_z)
        if abs(gap) <= ON_FLOOR and tilt <= LEVEL:
            return None
        if abs(gap) > REACH or tilt > MAX_TILT:
            return None
        axis = np.cross(normal, [0.0, 0.0, 1.0])
        norm = float(np.linalg.norm(axis))
        level = placement.rotation if norm < 1e-12 else \
            pin.exp3(axis * (tilt / norm)) @ placement.rotation
        p = placement.translation.copy()
        p[2] = ground_z
        duration = max(MIN_TIME, abs(gap) / SPEED, tilt / TURN)
        return cls(contact, pin.SE3(placement), pin.SE3(level, p), t, duration)

    def anchor(self, t: float) -> pin.SE3:
        """Where the contact holds its sole at time `t`: a minimum-jerk blend from `start` to
        `floor` (position along the straight line, rotation about one fixed axis)."""
        h = float(_BLEND.sample((t - self.t0) / self.duration).value[0])
        r0 = self.start.rotation
        rotation = r0 @ pin.exp3(h * pin.log3(r0.T @ self.floor.rotation))
        position = self.start.translation + h * (self.floor.translation - self.start.translation)
        return pin.SE3(rotation, position)

    def later(self, dt: float) -> Landing:
        """The same landing `dt` later (a held tick does not move the body: nor its anchor)."""
        return dataclasses.replace(self, t0=self.t0 + dt)

    def done(self, t: float) -> bool:
        """The anchor is on the floor from `t` on."""
        return t >= self.t0 + self.duration - 1e-12
