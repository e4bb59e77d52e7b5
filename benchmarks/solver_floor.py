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
import importlib
import json
import time

import numpy as np
import pinocchio as pin
from solver import CASES, tick_times  # benchmarks/solver.py: the same runs

import robotd.solver.levels as levels

solve_module = importlib.import_module("robotd.solver.tick")  # where the levels pass calls it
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
    timer = Timer()
    totals = dict.fromkeys(timer.seconds, 0.0)
    counts = {"calls": 0, "passes": 0}
    before: dict[str, float] = {}

    def start() -> None:
        before.update(timer.seconds, calls=timer.calls, passes=timer.passes)

    def stop() -> None:
        for k, v in timer.seconds.items():
            totals[k] += v - before[k]
        counts["calls"] += timer.calls - int(before["calls"])
        counts["passes"] += timer.passes - int(before["passes"])

    saved = {name: getattr(pin, name) for name in PIN_CALLS}
    saved_lapack = {name: getattr(levels, name) for name in LAPACK_CALLS}
    saved_stacked = solve_module.stacked_levels
    try:
        for name, fn in saved.items():
            setattr(pin, name, timer.wrap(fn, "pinocchio"))
        for name, fn in saved_lapack.items():
            setattr(levels, name, timer.wrap(fn, "lapack"))
        solve_module.stacked_levels = timer.wrap_levels(saved_stacked)
        times, _ = tick_times(config, choreo, min_ticks, (start, stop))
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
            "passes_per_tick": round(counts["passes"] / n, 2),
            "calls_per_tick": round(counts["calls"] / n, 1), "ticks": n}


if __name__ == "__main__":
    print(json.dumps({name: measure(*CASES[name]) for name in ("human34_reach", "op3_reach")}))
