"""Per-tick solve time of the consistency solver (solve only: kinematics, rows, levels, check,
correction), over ≥ 2000 ticks of the shipped reach choreographies, the choreography repeated as
often as needed. Correction ticks are counted and timed separately.

Prints one JSON line:
{"human34_reach": {"p50_ms", "p99_ms", "max_ms", "ticks", "corrected", "corrected_p50_ms",
                   "corrected_p99_ms"}, "op3_reach": {...}}
Targets (2-core machine): human34 p99 ≤ 1 ms including correction ticks, p50 ≤ 0.3 ms.
"""

from __future__ import annotations

import gc
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.motion import Motion
from robotd.solver import SolverParams, State, integrate, solve

ROOT = Path(__file__).resolve().parents[1] / "configs"
CASES = {"human34_reach": ("human34.yaml", "human34_reach.yaml"),
         "op3_reach": ("op3.yaml", "op3_reach.yaml"),
         "human34_fast_reach": ("human34.yaml", "human34_fast_reach.yaml")}


def tick_times(config: str, choreo: str, min_ticks: int = 2000,
               around_run: tuple[Callable[[], None], Callable[[], None]] | None = None
               ) -> tuple[list[float], list[bool]]:
    """Seconds per solve and whether it corrected, over whole runs of the choreography until
    `min_ticks`; `around_run` is called just before and after each run's ticks (the motion's
    set-up is not timed)."""
    robot = load_robot(ROOT / config)
    times: list[float] = []
    corrected: list[bool] = []
    while len(times) < min_ticks:
        motion = Motion(robot, load_choreography(ROOT / "choreography" / choreo, robot),
                        SolverParams.from_robot(robot))
        ws, params = motion.ws, motion.params
        contacts = list(motion.contacts.values())
        gc.collect()
        gc.disable()
        if around_run is not None:
            around_run[0]()
        active: tuple = ()  # the warm start, as `Motion.step` carries it
        try:
            for _ in range(int(round(motion.choreography.duration / params.dt))):
                state = State(motion.t, motion.q, motion.v, active)
                t0 = time.perf_counter()
                sol = solve(ws, state, motion.tracks, contacts, params)
                times.append(time.perf_counter() - t0)
                active = sol.active
                corrected.append(sol.corrected)
                motion.q, motion.v, _ = integrate(ws, motion.q, motion.v, sol.a, params.dt)
                motion.t += params.dt
        finally:
            gc.enable()
            if around_run is not None:
                around_run[1]()
    return times, corrected


def measure(config: str, choreo: str, min_ticks: int = 2000) -> dict:
    times, corrected = tick_times(config, choreo, min_ticks)
    ms = np.array(times) * 1e3
    corr = np.array(corrected)
    out = {"p50_ms": round(float(np.median(ms)), 4),
           "p99_ms": round(float(np.percentile(ms, 99)), 4),
           "max_ms": round(float(ms.max()), 4), "ticks": len(ms), "corrected": int(corr.sum())}
    if corr.any():
        out["corrected_p50_ms"] = round(float(np.median(ms[corr])), 4)
        out["corrected_p99_ms"] = round(float(np.percentile(ms[corr], 99)), 4)
    return out


if __name__ == "__main__":
    print(json.dumps({name: measure(*files) for name, files in CASES.items()}))
