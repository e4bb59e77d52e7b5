"""Strict constraints over whole planned motions, measured independently of the solver's own
diagnostics: the cases that once broke them (a Poppy punch at 50 Hz with the knees reaching
their straight-leg range, a two-hand punch at 200 Hz, an OP3 CoM sent 30 cm forward) and every
shipped choreography at 50, 200 and 500 Hz, planned as `robotd generate` does.

For every tick integrated: the ZMP and its margin recomputed from (q, v, θ̈) with a fresh
Pinocchio data and `pin.rnea`, in the hull of the active soles' corners; the largest
displacement of any active sole corner from where it was when the contact was made; the
integrator's clamp on a joint of a contact's chain. Held ticks (not integrated) are counted.

Prints one JSON line: {"cases": {name: {"ticks", "held", "invalid", "min_zmp_margin_mm",
"max_sole_drift_mm", "chain_clamps", "clamps", "gave_way_ticks", "demoted_ticks",
"solve_p50_ms", "solve_p99_ms"}}, "cpus", "load_1min"}. `--markdown`: a table instead.
Usage: strict.py [--markdown] [--solver native|python] [--rates 50,200,500]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from robotd.choreography import load_choreography
from robotd.core.geometry import convex_hull
from robotd.model import load_robot
from robotd.model.robot import sole_corners
from robotd.motion.motion import Motion
from robotd.solver import SolverParams
from robotd.solver.consistency import signed_margin

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"
DATA = REPO / "tests" / "data" / "strict"
ISSUE_CASES = {"poppy_punch_50hz": ("poppy_humanoid.yaml", DATA / "poppy_punch_50hz.yaml", 50),
               "poppy_two_hands_200hz": ("poppy_humanoid.yaml", DATA / "poppy_two_hands.yaml",
                                         200),
               "op3_com_far_200hz": ("op3.yaml", DATA / "op3_com_far.yaml", 200),
               "op3_com_far_50hz": ("op3.yaml", DATA / "op3_com_far.yaml", 50)}
# A Poppy standing nearly (and fully) straight at 50 Hz, as pypot runs it: its knee ranges end at
# straight legs, so they reach their range during the punch.
STRAIGHT = {"poppy_straight0.02_punch_50hz": 0.02, "poppy_straight0_punch_50hz": 0.0}
PREFIX = {"op3": "op3.yaml", "human34": "human34.yaml", "poppy": "poppy_humanoid.yaml",
          "omx": "open_manipulator_x.yaml"}


def chain_mask(robot, contacts) -> np.ndarray:
    """Per joint: on the chain from the root to one of these contacts' frames."""
    model = robot.model
    on = set()
    for c in contacts:
        on.update(model.supports[model.frames[c.frame_id].parentJoint])
    by_v = {model.joints[j].idx_v for j in on}
    return np.array([j.idx_v in by_v for j in robot.joints], dtype=bool)


def straight_poppy(out: Path, bend: float) -> Path:
    """configs/poppy_humanoid.yaml with hip −bend, knee 2·bend, ankle −bend, at 50 Hz."""
    text = (CONFIGS / "poppy_humanoid.yaml").read_text()
    for name, value in dict(l_hip_y=-bend, l_knee_y=2 * bend, l_ankle_y=-bend, r_hip_y=bend,
                            r_knee_y=-2 * bend, r_ankle_y=bend).items():
        text = re.sub(rf"(\n    {name}: )[-0-9.]+", rf"\g<1>{value:g}", text)
    out.write_text(re.sub(r"\n  rate_hz: \d+", "\n  rate_hz: 50", text))
    return out


def measure(config: str | Path, path: Path, rate: float, solver: str) -> dict:
    robot = load_robot(CONFIGS / config)
    choreo = load_choreography(path, robot)
    params = SolverParams.from_robot(robot, rate, solver=solver)
    motion = Motion(robot, choreo, params)
    model = robot.model
    data = model.createData()
    ticks = int(round(choreo.duration / params.dt))
    out = dict(ticks=ticks, held=0, invalid=0, chain_clamps=0, clamps=0, gave_way_ticks=0,
               demoted_ticks=0)
    margin, drift, times = np.inf, 0.0, []
    since: dict[str, np.ndarray] = {}
    for _ in range(ticks):
        q, v = motion.q.copy(), motion.v.copy()
        t0 = time.perf_counter()
        tick = motion.step()
        times.append(time.perf_counter() - t0)
        sol = tick.solution
        contacts = [c.contact for c in motion.contacts.values()]
        for name in list(since):
            if name not in motion.contacts:
                since.pop(name)
        out["gave_way_ticks"] += bool(sol.gave_way)
        out["demoted_ticks"] += bool(getattr(sol, "demoted", False))
        if getattr(sol, "held", False):
            out["held"] += 1
            continue
        if tick.clamped.any():
            out["clamps"] += 1
            out["chain_clamps"] += bool((tick.clamped & chain_mask(robot, contacts)).any())
        if contacts and not robot.fixed_base:
            tau = pin.rnea(model, data, q, v, sol.a)
            pin.framesForwardKinematics(model, data, q)
            f = data.oMi[1].act(pin.Force(tau[:6])).vector
            hull = convex_hull(np.vstack([sole_corners(data, c)[:, :2] for c in contacts]))
            ok = f[2] > 0 and np.hypot(f[0], f[1]) <= min(c.mu for c in contacts) * f[2]
            m = signed_margin(hull, (-f[4] / f[2], f[3] / f[2])) if f[2] > 0 else -np.inf
            out["invalid"] += not (ok and m >= 0)
            margin = min(margin, m)
        pin.framesForwardKinematics(model, data, motion.q)
        for c in contacts:
            now = sole_corners(data, c)
            start = since.setdefault(c.name, now)
            drift = max(drift, float(np.linalg.norm(now - start, axis=1).max()))
    out["min_zmp_margin_mm"] = round(1e3 * margin, 2) if np.isfinite(margin) else None
    out["max_sole_drift_mm"] = round(1e3 * drift, 4)
    ms = 1e3 * np.array(times)
    out["solve_p50_ms"] = round(float(np.median(ms)), 3)
    out["solve_p99_ms"] = round(float(np.percentile(ms, 99)), 3)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--solver", choices=("native", "python"), default="native")
    ap.add_argument("--rates", default="50,200,500")
    ap.add_argument("--only-issue", action="store_true", help="only the issue's cases")
    args = ap.parse_args(argv)
    cases = {}
    for name, (config, path, rate) in ISSUE_CASES.items():
        cases[name] = measure(config, path, rate, args.solver)
    with tempfile.TemporaryDirectory() as tmp:
        for name, bend in STRAIGHT.items():
            config = straight_poppy(Path(tmp) / f"{name}.yaml", bend)
            cases[name] = measure(config, DATA / "poppy_punch_50hz.yaml", 50, args.solver)
    for path in [] if args.only_issue else sorted((CONFIGS / "choreography").glob("*.yaml")):
        config = PREFIX[path.stem.split("_")[0]]
        for rate in (float(r) for r in args.rates.split(",")):
            cases[f"{path.stem}@{rate:g}"] = measure(config, path, rate, args.solver)
    result = {"solver": args.solver, "cases": cases, "cpus": os.cpu_count(),
              "load_1min": round(os.getloadavg()[0], 1)}
    if args.markdown:
        print("| case | ticks | held | invalid integrated | min ZMP margin (mm) | max sole drift "
              "(mm) | clamps (on a contact chain) | gave way / demoted ticks |")
        print("|---|---|---|---|---|---|---|---|")
        for name, c in cases.items():
            print(f"| {name} | {c['ticks']} | {c['held']} | {c['invalid']} | "
                  f"{c['min_zmp_margin_mm']} | {c['max_sole_drift_mm']} | {c['clamps']} "
                  f"({c['chain_clamps']}) | {c['gave_way_ticks']} / {c['demoted_ticks']} |")
    else:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
