"""Leader–follower teleoperation on two pty mocks (`robotd mockbus`), twin OpenManipulator-X arms
as a user starts them: the leader's servos torque off, moved by the mock's hand player (shoulder,
elbow, wrist and gripper, one after another, while the follower runs), `robotd run --config
FOLLOWER --leader LEADER`.

Measured from the two mocks' own traces (the servo side, not the daemon's word):
- latency: for every leader reading that moved a joint, how many follower goal writes after that
  read the goal carrying it came (0: the write of the tick that read it), p50 / p99 / max;
- at rest: the follower's present position against the leader's, per joint (mrad, or mm for the
  gripper's slide), at the end;
- a silent leader (its mock stopped mid-run): the follower's goals held, no fault.

Prints one JSON line; with --markdown, the docs' table instead.
Usage: python benchmarks/teleop.py [--runs N] [--duration S] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.support.arm_mock import omx_config  # noqa: E402
from tests.support.teleop import Twin, answers, goal_writes, latencies, run_teleop  # noqa: E402

HAND = ("--hand", "11:1800:+2", "--hand", "12:1500:+2.5", "--hand", "13:2400:+3",
        "--hand", "14:1900:+3.5", "--hand", "15:1900:+4")


def one_run(tmp: Path, duration: float) -> dict:
    (tmp / "f").mkdir(parents=True)
    (tmp / "l").mkdir()
    follower = omx_config(tmp / "f", "  stop: {action: hold, torque: keep}\n")
    leader = omx_config(tmp / "l")
    s = run_teleop(tmp, follower, leader, duration, hand=HAND)
    twin = Twin(follower, leader)
    lead = twin.angles(answers(s.leader, twin.present)[-1][1])
    rest = twin.angles(answers(s.follower, twin.present)[-1][1], lead=False)
    lat = latencies(s, twin, 1 / 200)  # the arm configs' rate
    clean = s.code == 0 and "fault" not in s.log.lower() and "ERROR" not in s.log
    return {"clean": clean, "latency_ticks": [x.ticks for x in lat if x.paced <= 1],
            "paced_over_ticks": [x.ticks - x.paced for x in lat if x.paced > 1],
            "rest_error": np.abs(rest - lead).tolist(),
            "joints": [b.name for _, b in twin.pairs]}


def silent_run(tmp: Path) -> dict:
    (tmp / "f").mkdir(parents=True)
    (tmp / "l").mkdir()
    follower = omx_config(tmp / "f", "  stop: {action: hold, torque: keep}\n")
    leader = omx_config(tmp / "l")
    s = run_teleop(tmp, follower, leader, 4.0, hand=("--hand", "12:1300:+0"),
                   kill_leader_after=1.0)
    twin = Twin(follower, leader)
    after = [w for t, w in goal_writes(s.follower, twin.goal) if t > s.leader_killed_at + 0.6]
    return {"held": bool(after) and all(w == after[0] for w in after),
            "said_once": s.log.count("the follower holds its pose") == 1,
            "faulted": "fault" in s.log.lower(), "exit": s.code}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="teleoperation runs (default 3)")
    ap.add_argument("--duration", type=float, default=8.0, help="seconds per run (default 8)")
    ap.add_argument("--markdown", action="store_true", help="the docs' table")
    args = ap.parse_args()
    os.nice(10)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            runs.append(one_run(Path(tmp) / f"run{k}", args.duration))
        silent = silent_run(Path(tmp) / "silent")
    lat = np.array([x for r in runs for x in r["latency_ticks"]])
    paced = np.array([x for r in runs for x in r["paced_over_ticks"]])
    rest = np.max([r["rest_error"] for r in runs], axis=0)
    result = {"runs": len(runs), "clean": sum(r["clean"] for r in runs),
              "latency_samples": int(lat.size),
              "latency_p50_ticks": float(np.percentile(lat, 50)) if lat.size else None,
              "latency_p99_ticks": float(np.percentile(lat, 99)) if lat.size else None,
              "latency_max_ticks": int(lat.max()) if lat.size else None,
              "paced_samples": int(paced.size),
              "paced_over_max_ticks": int(paced.max()) if paced.size else None,
              "rest_error": dict(zip(runs[0]["joints"], rest.tolist(), strict=True)),
              "silent_leader": silent}
    if not args.markdown:
        print(json.dumps(result))
        return 0
    print("| measure | value |\n|---|---|")
    print(f"| runs (clean) | {result['runs']} ({result['clean']} clean) |")
    print(f"| leader-read → follower-goal latency, p50 · p99 · max ({lat.size} readings that "
          f"moved a joint) | {result['latency_p50_ticks']:g} · "
          f"{result['latency_p99_ticks']:g} · {result['latency_max_ticks']} ticks |")
    print(f"| readings a joint's speed limit paces ({paced.size}): ticks beyond the pacing, "
          f"at most | {result['paced_over_max_ticks']} |")
    for name, err in result["rest_error"].items():
        unit, f = ("mm", 1e3) if name.startswith("gripper") else ("mrad", 1e3)
        print(f"| at rest, follower − leader, {name} | {f * err:.3f} {unit} |")
    print(f"| silent leader: goals held · said once · faulted | {silent['held']} · "
          f"{silent['said_once']} · {silent['faulted']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
