"""`robotd retarget` measured: for each robot (configs/op3.yaml, configs/poppy_humanoid.yaml) and
each CMU clip (tests/data/mocap: 131_01 walk, 131_03 hop), the whole clip retargeted with
planning and with `--kinematic`, then run through the daemon loop against MuJoCo
(robotd.apps.simulate, the physics proof's harness) with and without the consistency check.

Per run: the time to retarget and plan (reading the BVH to the written choreography) and the
consistency solver's pass over it (the report), the planned ticks valid, the planned and the
solver's ZMP margin, uprightness through the clip and the 2 s hold, the stance feet's slip in
physics (each active contact's sole drift from where that contact was made, judged after a
0.1 s settling), the landing error of every step (the robot's simulated sole 0.2 s after the
landing against where the scaled person's foot landed), the solver's sole height when each
planned contact is made (the largest |z|), and the track errors.

With --variants, the planned retarget of each robot and clip again mirrored, at 0.8× and 1.2×
speed and as two segments (motions the shipped clips do not show as they are). With
--perturbations, under ten small changes of the plan (`PERTURBATIONS`): a result that flips
under them is fragile.

Prints one JSON line; with --markdown, the table of docs/results/retarget.md.
Usage: python benchmarks/retarget.py [--markdown] [--jobs N] [--only TEXT] [--nice N]
       [--variants | --perturbations]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"OP3": ROOT / "configs" / "op3.yaml",
           "Poppy Humanoid": ROOT / "configs" / "poppy_humanoid.yaml"}
CLIPS = {"walk (131_01)": ROOT / "tests" / "data" / "mocap" / "cmu_131_01.bvh",
         "hop (131_03)": ROOT / "tests" / "data" / "mocap" / "cmu_131_03.bvh"}
VARIANTS = {"mirrored": {"mirror": True}, "0.8× speed": {"speed": 0.8},
            "1.2× speed": {"speed": 1.2}, "2–8 s": {"start": 2.0, "end": 8.0},
            "4.5–12 s": {"start": 4.5, "end": 12.0}}  # name → retarget Options
# Small changes of the plan (--perturbations): a clip whose result flips under them is fragile.
PERTURBATIONS = {"speed 0.9": {"speed": 0.9}, "speed 0.95": {"speed": 0.95},
                 "speed 1.05": {"speed": 1.05}, "speed 1.1": {"speed": 1.1},
                 "from 0.1 s": {"start": 0.1}, "from 0.2 s": {"start": 0.2},
                 "from 0.3 s": {"start": 0.3}, "to 14 s": {"end": 14.0},
                 "mirrored, speed 0.9": {"mirror": True, "speed": 0.9},
                 "mirrored, speed 1.1": {"mirror": True, "speed": 1.1}}
OPTIONS = {**VARIANTS, **PERTURBATIONS}
SETTLE = 0.1  # s after a contact is made before its slip counts
LANDED = 0.2  # s after a landing where the landing place is measured


def _stance_slip(robot, rec, events: list[tuple[float, str, bool]]) -> float:
    """The largest horizontal drift of an active contact's simulated sole from where it was
    SETTLE s after the contact was made (m)."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    t = np.asarray(rec["t"])
    q = np.asarray(rec["sim_q"])
    names = [c.name for c in robot.contacts]
    fids = [c.frame_id for c in robot.contacts]
    soles = np.empty((len(t), len(fids), 2))
    for k in range(len(t)):
        pin.framesForwardKinematics(model, data, q[k])
        for i, f in enumerate(fids):
            soles[k, i] = data.oMf[f].translation[:2]
    worst = 0.0
    for i, name in enumerate(names):
        on = [(0.0, True)] + [(e[0], e[2]) for e in events if e[1] == name]
        for j, (t0, active) in enumerate(on):
            if not active:
                continue
            t1 = on[j + 1][0] if j + 1 < len(on) else t[-1] + 1.0
            sel = (t >= t0 + SETTLE) & (t < t1)
            if sel.sum() < 2:
                continue
            ref = soles[np.argmax(sel), i]
            worst = max(worst, float(np.max(np.linalg.norm(soles[sel, i] - ref, axis=1))))
    return worst


def run(job: tuple[str, str, bool, str]) -> tuple[str, str, bool, str, dict]:
    from robotd.apps.simulate import simulate, summary
    from robotd.choreography import load_choreography
    from robotd.model import load_robot
    from robotd.recording.generate import generate
    from robotd.retarget.bvh import read_bvh
    from robotd.retarget.plan import Options, make_plan
    from robotd.retarget.report import build, steps
    from robotd.retarget.robot_parts import find_parts
    from robotd.retarget.skeleton_map import resolve
    from robotd.retarget.write import choreography_text
    from robotd.solver import SolverParams

    robot_label, clip_label, kinematic, variant = job
    robot = load_robot(CONFIGS[robot_label])
    t0 = time.perf_counter()
    clip = read_bvh(CLIPS[clip_label])
    m = resolve(clip.names, None, CLIPS[clip_label])
    parts = find_parts(robot, {})
    opts = Options(kinematic=kinematic, **OPTIONS.get(variant, {}))
    plan = make_plan(clip, m, parts, opts)
    out = Path(os.environ.get("TMPDIR", "/tmp")) / (
        f"retarget_{robot_label.split()[0]}_{clip_label.split()[0]}_{int(kinematic)}"
        f"{list(OPTIONS).index(variant) if variant else ''}.yaml")
    out.write_text(choreography_text(plan, parts, out.stem, CLIPS[clip_label].name,
                                     opts.key_rate, kinematic))
    t_plan = time.perf_counter() - t0
    choreo = load_choreography(out, robot)
    rec = generate(robot, choreo, SolverParams.from_robot(robot, None,
                                                          consistency=not kinematic))
    t_solve = time.perf_counter() - t0 - t_plan
    report = build(plan, rec, kinematic=kinematic)
    sim = simulate(robot, choreo, consistency=not kinematic)
    s = summary(sim)
    events = [(e.t, e.contact, e.active) for e in choreo.events]
    slip = _stance_slip(robot, sim, events)
    landing = []
    t_sim = np.asarray(sim["t"])
    q_sim = np.asarray(sim["sim_q"])
    import pinocchio as pin

    data = robot.model.createData()
    for st in steps(plan):
        k = min(int(np.searchsorted(t_sim, st.land + LANDED)), len(t_sim) - 1)
        pin.framesForwardKinematics(robot.model, data, q_sim[k])
        sole = data.oMf[parts.feet[st.side].frame_id].translation[:2]
        landing.append(float(np.linalg.norm(sole - np.asarray(st.person_xy))))
    err = {k: v for k, v in report["track_error_rms_mm"].items()
           if k not in {c.name for c in robot.contacts} and k != "posture"}
    return robot_label, clip_label, kinematic, variant, {
        "clip_s": round(float(plan.t[-1]), 2),
        "retarget_plan_s": round(t_plan, 3),
        "solver_s": round(t_solve, 3),
        "valid": round(report["valid_ticks"] / max(report["ticks"], 1), 4),
        "plan_zmp_margin_min_mm": report["plan_zmp_margin_min_mm"],
        "solver_zmp_margin_min_mm": report["zmp_margin_min_mm"],
        "upright_min": s["upright_min"],
        "fell": s["fell"],
        "stance_slip_mm": round(1e3 * slip, 1),
        "touchdown_height_max_mm": report["touchdown_height_max_mm"],
        "steps": len(landing),
        "landing_error_max_mm": round(1e3 * max(landing), 1) if landing else None,
        "planned_landing_error_max_mm": (max(x["error_mm"] for x in report["steps"])
                                         if report["steps"] else None),
        "both_feet_down_throughout": report["both_feet_down_throughout"],
        "changes": sorted({c["what"] for c in report["changes"]}),
        "track_error_rms_mm": err,
    }


def markdown(results: dict) -> str:
    lines = ["| robot | clip | mode | valid ticks | ZMP margin min (plan / solver) | upright "
             "min | fell | stance slip | sole at contact (solver) | steps · landing error max "
             "(physics / plan) | track error rms (mm/mrad) | retarget + plan · solver |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in results.items():
        robot, clip, mode = key.split(" / ")
        err = ", ".join(f"{k} {v:.0f}" for k, v in r["track_error_rms_mm"].items())
        land = (f"{r['steps']} · {r['landing_error_max_mm']:.0f} / "
                f"{r['planned_landing_error_max_mm']:.0f} mm" if r["steps"] else
                "0 (both feet down)" if r["both_feet_down_throughout"] else "0")
        lines.append(
            f"| {robot} | {clip} | {mode} | {100 * r['valid']:.1f} % | "
            f"{r['plan_zmp_margin_min_mm']:.1f} / {r['solver_zmp_margin_min_mm']:.1f} mm | "
            f"{r['upright_min']:.3f} | {'**yes**' if r['fell'] else 'no'} | "
            f"{r['stance_slip_mm']:.1f} mm | {r['touchdown_height_max_mm']:.1f} mm | {land} | "
            f"{err} | "
            f"{r['retarget_plan_s']:.2f} s · {r['solver_s']:.2f} s for {r['clip_s']:.1f} s |")
    return "\n".join(lines)


def _mode(kinematic: bool, variant: str) -> str:
    """The table's mode: planned or kinematic, and the variant."""
    return ("kinematic" if kinematic else "planned") + (f", {variant}" if variant else "")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", metavar="TEXT", help="only the runs whose label contains TEXT "
                    "(comma-separated: any of them), e.g. --only 'poppy,op3 hop'")
    ap.add_argument("--nice", type=int, default=0, help="niceness of this process")
    ap.add_argument("--variants", action="store_true", help="the planned runs mirrored, sped "
                    "up and down and as segments instead")
    ap.add_argument("--perturbations", action="store_true", help="the planned runs under "
                    "small changes instead (speed ±5 and ±10 %%, later starts, an earlier end, "
                    "mirrored at 0.9× and 1.1×)")
    args = ap.parse_args()
    if args.nice:
        os.nice(args.nice)
    wanted = [w.strip().lower() for w in (args.only or "").split(",") if w.strip()]
    modes = ([(False, v) for v in VARIANTS] if args.variants else
             [(False, v) for v in PERTURBATIONS] if args.perturbations else
             [(False, ""), (True, "")])
    jobs = [(r, c, k, v) for c in CLIPS for r in CONFIGS for k, v in modes
            if not wanted or any(w in f"{r} {c} {_mode(k, v)}".lower() for w in wanted)]
    if not jobs:
        sys.exit(f"--only {args.only!r} matches no run")
    results = {}
    with ProcessPoolExecutor(args.jobs) as pool:
        for robot, clip, kinematic, variant, r in pool.map(run, jobs):
            key = f"{robot} / {clip} / {_mode(kinematic, variant)}"
            results[key] = r
            print(json.dumps({key: r}), file=sys.stderr, flush=True)  # progress
    print(markdown(results) if args.markdown else json.dumps(results))


if __name__ == "__main__":
    main()
