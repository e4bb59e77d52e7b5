"""`robotd generate`: run solver + integration offline, as the daemon would, into an NPZ file."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robotd.choreography import Choreography
from robotd.model.actuators import actuator_figures
from robotd.model.robot import Robot
from robotd.motion import Motion
from robotd.solver import SolverParams

CHECKS = ("pull", "friction", "zmp", "yaw", "margin", "capture")


@dataclass
class Recording:
    """Arrays of a run, the NPZ format (see README)."""

    arrays: dict[str, np.ndarray]

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]


class Recorder:
    """Collects ticks of a Motion into the NPZ arrays."""

    def __init__(self, motion: Motion):
        self.motion = motion
        self.rows: dict[str, list] = {k: [] for k in (
            "t", "q", "v", "a", "zmp", "wrench", "polygon", "valid", "corrected", "track_error",
            "goal", "torque", "com", "capture_point", "zmp_margin", "failed_checks", "damping",
            "clamped")}

    def add(self, t: float, q: np.ndarray, v: np.ndarray, tick) -> None:
        m, sol, r = self.motion, tick.solution, self.rows
        ws = m.ws
        r["t"].append(t)
        r["q"].append(q)
        r["v"].append(v)
        r["a"].append(sol.a)
        r["zmp"].append(sol.zmp)
        r["wrench"].append(sol.wrench)
        r["polygon"].append(sol.polygon)
        r["valid"].append(sol.valid)
        r["corrected"].append(sol.corrected)
        r["track_error"].append([sol.track_errors.get(n, np.nan) for n in m.names])
        r["goal"].append(tick.goal)
        r["torque"].append(tick.torque)
        r["com"].append(ws.kin.com()[0].copy())
        r["capture_point"].append(sol.capture_point)
        r["zmp_margin"].append(sol.zmp_margin)
        r["failed_checks"].append([c in sol.failed for c in CHECKS])
        r["damping"].append(sol.damping)
        r["clamped"].append(tick.clamped.any())

    def recording(self) -> Recording:
        m, r = self.motion, self.rows
        k = max([len(p) for p in r["polygon"]] + [1])
        poly = np.full((len(r["polygon"]), k, 2), np.nan)
        for i, p in enumerate(r["polygon"]):
            poly[i, : len(p)] = p
        arrays = {key: np.array(val) for key, val in r.items() if key != "polygon"}
        arrays.update(
            polygon=poly, joint_names=np.array([j.name for j in m.robot.joints]),
            track_names=np.array(m.names), check_names=np.array(CHECKS),
            joint_lower=m.ws.lower.copy(), joint_upper=m.ws.upper.copy(),
            torque_limit=np.array([actuator_figures(m.robot, j).torque if j.servo else np.nan
                                   for j in m.robot.joints]),
            rate_hz=np.array(1.0 / m.params.dt), robot=np.array(m.robot.name),
            choreography=np.array(m.choreography.name),
            consistency=np.array(m.params.consistency))
        return Recording(arrays)


def generate(robot: Robot, choreography: Choreography, params: SolverParams,
             duration: float | None = None) -> Recording:
    motion = Motion(robot, choreography, params)
    recorder = Recorder(motion)
    ticks = int(round((duration if duration is not None else choreography.duration) / params.dt))
    for _ in range(ticks):
        t, q, v = motion.t, motion.q, motion.v
        tick = motion.step()
        recorder.add(t, q, v, tick)
        if not np.all(np.isfinite(tick.solution.a)):
            break
    return recorder.recording()
