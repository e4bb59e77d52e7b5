"""`robotd generate`: run solver + integration offline, as the daemon would, into an NPZ file."""

from __future__ import annotations

import numpy as np

from robotd.choreography import Choreography
from robotd.model.robot import Robot
from robotd.motion import Motion
from robotd.recording import Recorder, Recording
from robotd.solver import SolverParams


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
