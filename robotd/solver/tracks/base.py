"""The track interface: a frame quantity r with J v = ṙ, a target trajectory and feedback gains.

Each track gives its error, Jacobian, drift J̇v and reference acceleration
r̈_ref = r̈_d + K_d (ṙ_d − ṙ) + K_p (r_d − r); its row in the solve is J θ̈ = r̈_ref − J̇v.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.trajectory import Sample, Trajectory

Priority = Literal["high", "low", "posture"]


@dataclass(frozen=True)
class Gains:
    kp: float  # 1/s²
    kd: float  # 1/s


class Track(ABC):
    """A choreography track. `relative` targets are offsets from the value at `bind` time."""

    dim: int
    max_error: float = 0.05  # m (rad for orientations, per joint for postures); see clip_error

    def __init__(self, name: str, trajectory: Trajectory | None = None, *,
                 priority: Priority = "low", weight: float = 1.0,
                 gains: Gains = Gains(100.0, 20.0), relative: bool = True):
        self.name = name
        self.priority: Priority = priority
        self.weight = float(weight)
        self.gains = gains
        self.relative = relative
        self.trajectory = trajectory if trajectory is not None else Trajectory.constant(
            np.zeros(self.dim))
        self.origin: np.ndarray | None = None
        self._held: dict[bool, Sample] = {}  # targets before the first / after the last keyframe

    # --- the quantity -------------------------------------------------------------------------
    @abstractmethod
    def compute_jacobian(self, kin: Kinematics) -> np.ndarray:
        """J (dim × nv) with J v = ṙ."""

    @abstractmethod
    def compute_drift(self, kin: Kinematics) -> np.ndarray:
        """J̇ v (dim)."""

    @abstractmethod
    def compute_value(self, kin: Kinematics) -> np.ndarray:
        """Current value r (a vector; orientation tracks return their rotation matrix)."""

    def compute_rate(self, kin: Kinematics) -> np.ndarray:
        return self.compute_jacobian(kin) @ kin.v

    def compute_error(self, kin: Kinematics, target: Sample) -> np.ndarray:
        """r_d − r."""
        return target.value - self.compute_value(kin)

    # --- the target ---------------------------------------------------------------------------
    def bind(self, kin: Kinematics) -> None:
        """Record the current value as the origin of relative targets (at choreography start)."""
        self.origin = np.array(self.compute_value(kin), dtype=float)
        self._held = {}

    def target(self, t: float) -> Sample:
        s = self.trajectory.sample(t)
        if self.relative:
            if not s.moving:  # held: the same sample every tick
                after = t > self.trajectory.times[0]
                held = self._held.get(after)
                if held is None:
                    held = self._held[after] = self._relative(s)
                return held
            return self._relative(s)
        return s

    def _relative(self, s: Sample) -> Sample:
        if self.origin is None:
            raise RuntimeError(f"track {self.name!r} has relative targets but was never bound")
        return Sample(self.origin + s.value, s.velocity, s.acceleration, s.moving)

    def set_trajectory(self, trajectory: Trajectory, relative: bool | None = None) -> None:
        if trajectory.dim != self.trajectory.dim:
            raise ValueError(f"track {self.name!r} takes {self.trajectory.dim} values, "
                             f"got {trajectory.dim}")
        self.trajectory = trajectory
        self._held = {}
        if relative is not None:
            self.relative = relative

    # --- the row ------------------------------------------------------------------------------
    def clip_error(self, error: np.ndarray) -> np.ndarray:
        """The error the feedback acts on, limited to `max_error` (norm): an unreachable target
        then asks for a bounded acceleration instead of one that grows with the distance."""
        sq = float(error @ error)
        limit = self.max_error
        return error * (limit / math.sqrt(sq)) if sq > limit * limit else error

    def reference_acceleration(self, kin: Kinematics, target: Sample,
                               error: np.ndarray | None = None) -> np.ndarray:
        if error is None:
            error = self.compute_error(kin, target)
        return self.feedback(target, self.compute_rate(kin), error, float(error @ error))

    def feedback(self, target: Sample, rate: np.ndarray, error: np.ndarray, sq: float,
                 drift: np.ndarray | None = None) -> np.ndarray:
        """r̈_ref (− J̇v when `drift` is given), with `sq` = |error|².

        A target further than `max_error` is not being followed any more: the error is clipped
        and the target's own velocity and acceleration are left out, so the track pulls toward it
        with a bounded acceleration and damps its speed instead of racing after a target it
        cannot reach (which would drive the rest of the body ever faster to keep up)."""
        g = self.gains
        limit = self.max_error
        out = g.kp * error if sq <= limit * limit else g.kp * self.clip_error(error)
        out -= g.kd * rate
        if drift is not None:
            out -= drift
        if target.moving and sq <= limit * limit:
            out += target.acceleration + g.kd * target.velocity
        return out

    def row(self, kin: Kinematics, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(J, r̈_ref − J̇v, |error|) of this track at time t."""
        target = self.target(t)
        error = self.compute_error(kin, target)
        sq = float(error @ error)
        rhs = self.feedback(target, self.compute_rate(kin), error, sq, self.compute_drift(kin))
        return self.compute_jacobian(kin), rhs, math.sqrt(sq)
