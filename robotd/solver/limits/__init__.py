"""Limits beside the tracks: inequalities on θ̈ (joint ranges and speeds, the base's tilt), each
giving the rows that hold it at its bound when the active set takes it in."""

from robotd.solver.limits.joint_range import JointBox, JointRange
from robotd.solver.limits.tilt import BaseTilt, TiltRow

__all__ = ["BaseTilt", "JointBox", "JointRange", "TiltRow"]
