"""The active set of one try at a tick: the limits held at their bounds as strict rows (joints at
a range or speed bound, the base at its tilt limit) while the levels are solved.

A solve adds the joints whose θ̈ leaves its box (`add_violators`) and the tilt row once it binds
(`bind_tilt`), and solves again; a warm start (the rows the last tick ended with) joins the
first solve on probation (`hinted`), each row dropped again when the solve does not need it
(`unneeded`). Every solve saves the rows it was solved with (`save`, an `ActiveRows`), and each
try of the correction starts from a restored copy of them (`restored`), so a rejected try leaves
nothing behind.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from robotd.solver.limits import JointBox, TiltRow

Warm = tuple[tuple[int, int], ...]  # (joint index, +1 upper / −1 lower bound): `State.active`


class ActiveRows(NamedTuple):
    """The rows one θ̈ was solved with (a saved `ActiveSet`; not changed after)."""

    joints: dict[int, float]  # joint index → the θ̈ it is held at, in the order they joined
    sides: dict[int, int]  # joint index → +1 upper, −1 lower bound
    tilt: TiltRow | None  # the base's tilt row, once it bound

    def warm_start(self) -> Warm:
        """The rows for the next tick's `State.active`."""
        return tuple((j, self.sides[j]) for j in sorted(self.joints))

    def limited(self, names: Sequence[str]) -> list[str]:
        """The joints held (by name, joint order), and "base_tilt" when the tilt row was."""
        return [names[i] for i in sorted(self.joints)] + ["base_tilt"] * (self.tilt is not None)


class ActiveSet:
    """The rows of one try (see the module). `joints` keeps the order the rows joined in: it is
    their order in the solve."""

    __slots__ = ("hinted", "joints", "sides", "tilt")

    def __init__(self, joints: dict[int, float] | None = None,
                 sides: dict[int, int] | None = None, tilt: TiltRow | None = None,
                 hinted: set[int] | None = None):
        self.joints: dict[int, float] = {} if joints is None else joints
        self.sides: dict[int, int] = {} if sides is None else sides
        self.tilt = tilt
        self.hinted: set[int] = set() if hinted is None else hinted  # warm-start rows on probation

    @classmethod
    def warm(cls, warm: Warm, box: JointBox) -> ActiveSet:
        """The warm start's rows, each at this tick's bound of its side, all on probation."""
        joints, sides = {}, {}
        for j, side in warm:
            joints[j] = float(box.hi[j] if side > 0 else box.lo[j])
            sides[j] = side
        return cls(joints, sides, None, set(joints))

    @classmethod
    def restored(cls, saved: ActiveRows) -> ActiveSet:
        """A set holding the saved rows (none on probation)."""
        return cls(dict(saved.joints), dict(saved.sides), saved.tilt)

    def save(self) -> ActiveRows:
        """The rows as they are now (a copy)."""
        return ActiveRows(dict(self.joints), dict(self.sides), self.tilt)

    def drop(self, joints: Iterable[int]) -> bool:
        """Remove these joints' rows (and from probation). True when any were named."""
        joints = set(joints)
        for j in joints:
            self.joints.pop(j, None)
            self.sides.pop(j, None)
        self.hinted -= joints
        return bool(joints)

    def unneeded(self, duals: np.ndarray | None) -> set[int]:
        """The rows on probation the solve does not need: those whose dual pulls the joint
        toward its bound (`stacked_levels`: a row for θ̈ ≤ b is needed where y ≤ 0, θ̈ ≥ b where
        y ≥ 0). `duals`: one per joint row, in `joints` order; None (the levels were solved one
        by one): all of them, to start cold."""
        if duals is None:
            return set(self.hinted)
        hinted, sides = self.hinted, self.sides
        return {j for j, y in zip(self.joints, duals.tolist(), strict=True)
                if j in hinted and sides[j] * y > 0.0}

    def add_violators(self, aj: np.ndarray, box: JointBox, per_pass: int = 3) -> bool:
        """Add rows θ̈_j = bound for the joints whose θ̈_j (`aj`, joint order) leaves its
        interval furthest, at most `per_pass` at a time: the levels are solved again with them
        before the next ones are judged, because fixing one joint often brings the others back
        inside, and fixing all violators at once can ask the contacts for the impossible. True
        when rows were added."""
        lo, hi = box.lo, box.hi
        excess = np.maximum(aj - hi, lo - aj)
        if not excess.max(initial=0.0) > 1e-9:
            return False
        joints, sides = self.joints, self.sides
        added = 0
        for i in np.argsort(-excess).tolist():
            if excess[i] <= 1e-9 or added == per_pass:
                break
            if i not in joints:
                upper = aj[i] > hi[i]
                joints[i] = float(hi[i] if upper else lo[i])
                sides[i] = 1 if upper else -1
                added += 1
        return added > 0

    def bind_tilt(self, tilt: TiltRow | None, a: np.ndarray) -> bool:
        """Hold the base at its tilt limit when θ̈ `a` leans it further (once). True when the
        row was added."""
        if tilt is None or self.tilt is not None or not tilt.binds(a):
            return False
        self.tilt = tilt
        return True
