"""The solver's scratch for one robot: Pinocchio data, the joints' index arrays, the limits, the
support hull and the row stacks of the track sets it was given (`Workspace`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from robotd.core.bounds import LIMITS
from robotd.model.robot import Robot
from robotd.solver.consistency import HullCache
from robotd.solver.kinematics import Kinematics
from robotd.solver.limits import BaseTilt, JointRange
from robotd.solver.projection import ContactProjection
from robotd.solver.rows import RowStack
from robotd.solver.tracks.base import Track
from robotd.solver.tracks.contact import ContactTrack

if TYPE_CHECKING:
    from robotd.solver.compiled import NativeSolver


class Workspace:
    """Scratch buffers for one robot (Pinocchio data, index arrays, its limits). `solve` is a
    pure function of its inputs: nothing here carries from one tick into the next result."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.model
        self.kin = Kinematics(robot.model)
        self.dyn = robot.model.createData()
        self.nv = robot.model.nv
        self.free = not robot.fixed_base
        self.mass = robot.mass
        self.idx_q = np.array([j.idx_q for j in robot.joints], dtype=int)
        self.idx_v = np.array([j.idx_v for j in robot.joints], dtype=int)
        self.lower = np.array([j.lower for j in robot.joints])
        self.upper = np.array([j.upper for j in robot.joints])
        self.names = [j.name for j in robot.joints]
        self.projection = ContactProjection(robot.model, self.idx_q, self.idx_v, self.lower,
                                            self.upper)
        self.zero_v = np.zeros(self.nv)
        self.joint_range = JointRange(self.nv, self.idx_q, self.idx_v, self.lower, self.upper,
                                      np.array([j.max_velocity for j in robot.joints]))
        self.tilt = BaseTilt(self.nv) if self.free else None
        self.hull = HullCache()
        self._stacks: dict[tuple, RowStack] = {}
        self._chains: dict[tuple[str, ...], np.ndarray] = {}
        self.native: NativeSolver | None = None  # the compiled core's solver, on first use

    def chain_mask(self, contacts: Sequence) -> np.ndarray:
        """Per joint (joint order): True when it moves one of these contacts' frames relative
        to the base (it is on the chain from the root to the frame). Cached per contact set."""
        key = tuple(c.name for c in contacts)
        mask = self._chains.get(key)
        if mask is None:
            on = set()
            for c in contacts:
                on.update(self.model.supports[self.model.frames[c.frame_id].parentJoint])
            by_v = {self.model.joints[j].idx_v: j for j in on}
            mask = np.array([int(i) in by_v for i in self.idx_v.tolist()], dtype=bool)
            mask.flags.writeable = False
            self._chains[key] = mask
        return mask

    def stack(self, contacts: Sequence[ContactTrack], tracks: Sequence[Track]) -> RowStack:
        """The row stack of these contacts and tracks, made on first use. Keyed by identity (the
        stack holds the tracks, so the identities stay unique while it is cached) and checked
        against what shapes it (priority, weight, gains, rows), so a changed track is restacked."""
        key = (tuple(map(id, contacts)), tuple(map(id, tracks)))
        stack = self._stacks.get(key)
        if stack is None or stack.signature != RowStack.signature_of(tracks):
            if len(self._stacks) >= LIMITS.solver_stacks:
                self._stacks.clear()
            stack = self._stacks[key] = RowStack(self.nv, contacts, tracks)
        return stack
