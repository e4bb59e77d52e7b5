"""Target trajectories from keyframes, with continuous acceleration, held after the last one."""

from __future__ import annotations

import bisect
import math
from typing import NamedTuple

import numpy as np
from scipy.interpolate import make_interp_spline


class Sample(NamedTuple):
    """A target value and its first two time derivatives (a named tuple: made every tick)."""

    value: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    moving: bool = True  # False: velocity and acceleration are zero


class Trajectory:
    """Keyframes (t_i, x_i) interpolated by quintic blends (zero velocity and acceleration at every
    keyframe: C² and never overshooting) or a quintic B-spline through all of them (C⁴ inside,
    zero velocity and acceleration at both ends). Before the first keyframe the first value
    holds, after the last one the last value, so the whole trajectory has continuous
    acceleration."""

    def __init__(self, times: np.ndarray, values: np.ndarray, interpolation: str = "quintic"):
        t = np.asarray(times, dtype=float)
        x = np.asarray(values, dtype=float).reshape(len(t), -1)
        if len(t) == 0 or np.any(np.diff(t) <= 0):
            raise ValueError("keyframe times must be strictly increasing")
        self.times, self.values, self.interpolation = t, x, interpolation
        self.dim = x.shape[1]
        zero = np.zeros(self.dim)
        zero.flags.writeable = False
        first, last = x[0].copy(), x[-1].copy()
        first.flags.writeable = last.flags.writeable = False
        self._first = Sample(first, zero, zero, moving=False)
        self._last = Sample(last, zero, zero, moving=False)
        self._t_first, self._t_last = float(t[0]), float(t[-1])
        self._t_list = t.tolist()
        self._dx = np.diff(x, axis=0)
        self._spline = None  # per interval: Taylor coefficients at its start, 6 × dim
        if interpolation == "spline" and len(t) >= 2:
            rest = [(1, np.zeros(self.dim)), (2, np.zeros(self.dim))]
            spline = make_interp_spline(t, x, k=5, bc_type=(rest, rest), axis=0)
            # The quintic on [t_i, t_i+1) is its Taylor polynomial at t_i (the B-spline's
            # derivatives are right-continuous there): one small product per sample instead of
            # three B-spline evaluations (~45 µs a tick).
            self._spline = [np.array([spline(t_i, nu=j) / math.factorial(j) for j in range(6)])
                            for t_i in t[:-1]]

    @classmethod
    def constant(cls, value: np.ndarray) -> Trajectory:
        return cls(np.array([0.0]), np.asarray(value, dtype=float)[None, :])

    @classmethod
    def continuing(cls, t0: float, start: Sample, to: np.ndarray, duration: float) -> Trajectory:
        """From `start` (value, velocity and acceleration at t0) to `to` at rest at t0 +
        `duration`: the quintic that matches all six (a new target taken while the old one is
        still moving goes on from where, and how fast, the old one was)."""
        x0 = np.asarray(start.value, dtype=float)
        v0 = np.asarray(start.velocity, dtype=float)
        a0 = np.asarray(start.acceleration, dtype=float)
        x1 = np.asarray(to, dtype=float)
        h = float(duration)
        # built as a blend (no B-spline fitted), then given the one quintic below as its spline
        traj = cls(np.array([t0, t0 + h]), np.vstack([x0, x1]))
        traj.interpolation = "spline"
        # c3..c5 of x0 + v0 s + a0/2 s² + c3 s³ + c4 s⁴ + c5 s⁵ with x(h) = x1, x'(h) = x''(h) = 0
        m = np.array([[h**3, h**4, h**5], [3 * h**2, 4 * h**3, 5 * h**4],
                      [6 * h, 12 * h**2, 20 * h**3]])
        rhs = np.vstack([x1 - x0 - v0 * h - a0 * h * h / 2, -v0 - a0 * h, -a0])
        high = np.linalg.solve(m, rhs)
        traj._spline = [np.vstack([x0, v0, a0 / 2, high])]
        return traj

    def columns(self, start: int, stop: int) -> Trajectory:
        """The same trajectory of components start…stop-1 only (its quintics' columns, so a
        `continuing` one stays continuing)."""
        out = Trajectory(self.times, self.values[:, start:stop])
        out.interpolation = self.interpolation
        if self._spline is not None:
            out._spline = [c[:, start:stop].copy() for c in self._spline]
        return out

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def is_constant_at(self, t: float, margin: float = 0.0) -> bool:
        """True when the target neither moves at t nor within `margin` of it."""
        return (len(self.times) == 1 or t - margin >= self._t_last
                or t + margin <= self._t_first)

    def sample(self, t: float) -> Sample:
        """Value, velocity and acceleration at t (read-only arrays: copy before changing)."""
        if t <= self._t_first:
            return self._first
        if t >= self._t_last:
            return self._last
        values = self.values
        i = bisect.bisect_right(self._t_list, t) - 1
        if self._spline is not None:
            h = t - self._t_list[i]
            h2 = h * h
            h3 = h2 * h
            powers = np.array([[1.0, h, h2, h3, h3 * h, h3 * h2],
                               [0.0, 1.0, 2 * h, 3 * h2, 4 * h3, 5 * h3 * h],
                               [0.0, 0.0, 2.0, 6 * h, 12 * h2, 20 * h3]])
            x, xd, xdd = powers @ self._spline[i]
            return Sample(x, xd, xdd)
        t0 = self._t_list[i]
        h = self._t_list[i + 1] - t0
        s = (t - t0) / h
        # Minimum-jerk blend: 10 s³ − 15 s⁴ + 6 s⁵ and its derivatives.
        dx = self._dx[i]
        return Sample(values[i] + (s**3 * (10 - 15 * s + 6 * s * s)) * dx,
                      (30 * s * s * (1 - s) ** 2 / h) * dx,
                      (60 * s * (1 - s) * (1 - 2 * s) / (h * h)) * dx)
