"""What of a solver tick is compiled work: the same run as `solver.py` (the shipped reach
choreographies, ≥ 2000 ticks), with every call into Pinocchio and into LAPACK timed from the
inside, and the largest BLAS product of each pass over the levels (the Gram matrix S Sᵀ)
timed on the tick's own sizes. What is left of the tick is the interpreter: Python, and
numpy's operations on arrays of a few dozen numbers, which cost their ~1 µs call each.

Prints one JSON line, per choreography: {"tick_p50_us", "pinocchio_us", "lapack_us",
"gram_us", "compiled_us", "compiled_share", "passes_per_tick", "calls_per_tick"} (means per
tick, except the p50).
Usage: solver_floor.py
"""

from __future__ import annotations

import functools
import gc
import importlib
import json
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import robotd.solver.levels as levels
from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.motion import Motion
from robotd.solver import SolverParams, State, integrate, solve

solve_module = importlib.import_module("robotd.solver.solve")  # the package exports `solve`
ROOT = Path(__file__).resolve().parents[1] / "configs"
CASES = {"human34_reach": ("human34.yaml", "human34_reach.yaml"),
         "op3_reach": ("op3.yaml", "op3_reach.yaml")}
PIN_CALLS = ("forwardKinematics", "computeJointJacobians", "updateFramePlacements",
             "getFrameJacobian", "getFrameClassicalAcceleration", "centerOfMass",
             "jacobianCenterOfMass", "rnea", "crba", "log3", "exp3", "Force")
LAPACK_CALLS = ("_dpotrf", "_dtrtri", "_dpotrs", "_dtrtrs", "_dposv")


class Timer:
    def __init__(self) -> None:
        self.seconds = {"pinocchio": 0.0, "lapack": 0.0, "gram": 0.0}
        self.calls = 0
        self.passes = 0

    def wrap(self, fn, kind: str):
        seconds, clock = self.seconds, time.perf_counter

        @functools.wraps(fn)
        def timed(*args, **kw):
            t0 = clock()
            out = fn(*args, **kw)
            seconds[kind] += clock() - t0
            self.calls += 1
            return out
        return timed

    def wrap_levels(self, fn):
        """Each pass over the levels: its Gram product timed again on the same rows."""
        @functools.wraps(fn)
        def counted(offset, jac, rhs, scale, *rest):
            s = jac if scale is None else jac * scale
            t0 = time.perf_counter()
            s @ s.T
            self.seconds["gram"] += time.perf_counter() - t0
            self.passes += 1
            return fn(offset, jac, rhs, scale, *rest)
        return counted


def measure(config: str, choreo: str, min_ticks: int = 2000) -> dict:
    robot = load_robot(ROOT / config)
    timer = Timer()
    saved = {name: getattr(pin, name) for name in PIN_CALLS}
    saved_lapack = {name: getattr(levels, name) for name in LAPACK_CALLS}
    saved_stacked = solve_module.stacked_levels
    times: list[float] = []
    totals = {k: 0.0 for k in timer.seconds}
    calls = passes = 0
    try:
        for name, fn in saved.items():
            setattr(pin, name, timer.wrap(fn, "pinocchio"))
        for name, fn in saved_lapack.items():
            setattr(levels, name, timer.wrap(fn, "lapack"))
        solve_module.stacked_levels = timer.wrap_levels(saved_stacked)
        while len(times) < min_ticks:
            motion = Motion(robot, load_choreography(ROOT / "choreography" / choreo, robot),
                            SolverParams.from_robot(robot))
            ws, params = motion.ws, motion.params
            contacts = list(motion.contacts.values())
            before = dict(timer.seconds)  # the motion's set-up is not a tick
            calls0, passes0 = timer.calls, timer.passes
            gc.collect()
            gc.disable()
            try:
                for _ in range(int(round(motion.choreography.duration / params.dt))):
                    state = State(motion.t, motion.q, motion.v)
                    t0 = time.perf_counter()
                    sol = solve(ws, state, motion.tracks, contacts, params)
                    times.append(time.perf_counter() - t0)
                    motion.q, motion.v, _ = integrate(ws, motion.q, motion.v, sol.a, params.dt)
                    motion.t += params.dt
            finally:
                gc.enable()
            for k, v in timer.seconds.items():
                totals[k] += v - before[k]
            calls += timer.calls - calls0
            passes += timer.passes - passes0
    finally:
        for name, fn in saved.items():
            setattr(pin, name, fn)
        for name, fn in saved_lapack.items():
            setattr(levels, name, fn)
        solve_module.stacked_levels = saved_stacked
    n = len(times)
    per_tick = {k: v / n * 1e6 for k, v in totals.items()}
    compiled = sum(per_tick.values())
    tick = float(np.median(times)) * 1e6
    mean_tick = float(np.mean(times)) * 1e6
    return {"tick_p50_us": round(tick, 1), "tick_mean_us": round(mean_tick, 1),
            "pinocchio_us": round(per_tick["pinocchio"], 1),
            "lapack_us": round(per_tick["lapack"], 1), "gram_us": round(per_tick["gram"], 1),
            "compiled_us": round(compiled, 1), "compiled_share": round(compiled / mean_tick, 3),
            "passes_per_tick": round(passes / n, 2),
            "calls_per_tick": round(calls / n, 1), "ticks": n}


if __name__ == "__main__":
    print(json.dumps({name: measure(*files) for name, files in CASES.items()}))
