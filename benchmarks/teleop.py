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

The dissimilar follower (`tool`): an OP3 (`configs/op3.yaml` on its mock) whose right hand
follows the arm's tool at half size (its config's `leader: {track: r_hand, scale: 0.5}`), the
arm's base, shoulder and wrist moved one after another (0.1 rad each, 1.5 s apart), `robotd run
--config op3.yaml --leader open_manipulator_x.yaml --record FILE`. From the follower's recording
and the two traces:
- validity: the planned ticks whose consistency check passed, of all; the soles' largest drift;
- target latency: in one process (the part and the motion, a scripted leader), how many ticks
  after a leader reading that moved the tool the hand's target took it (0: that tick's solve);
- goal onset: on the mocks, for each time the person starts moving the arm, how many follower
  goal writes after that leader read the first that moved the right arm's servos by a tick;
- tracking: the hand's distance from its track's reference, largest over the run and at the
  end; and at the end, the hand's displacement against half the leader tool's (forward
  kinematics on the leader's URDF from its traced ticks).

Prints one JSON line; with --markdown, the docs' tables instead.
Usage: python benchmarks/teleop.py [--runs N] [--duration S] [--case twin|tool|all] [--markdown]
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

import pinocchio as pin  # noqa: E402

from robotd.model import load_robot  # noqa: E402
from robotd.recording.npz import load_arrays  # noqa: E402
from tests.support.arm_mock import omx_config  # noqa: E402
from tests.support.teleop import (  # noqa: E402
    LeaderTool,
    ToolRig,
    Twin,
    answers,
    goal_writes,
    latencies,
    onsets,
    op3_follower,
    run_teleop,
)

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


# The dissimilar case: the arm's base, shoulder and wrist, 0.1 rad each, one after another.
TOOL_HAND = ("--hand", "11:2167:+8", "--hand", "12:2126:+9.5", "--hand", "14:2170:+11")
TOOL_DURATION = 14.0  # s of the follower's motion (the arm moves from about 5 s in)
RIGHT_ARM = [1, 3, 5]  # the OP3's right shoulder pitch, shoulder roll and elbow


def soles_drift(robot, q: np.ndarray) -> float:
    """The largest distance either sole frame moved from where it was at the first tick [m]."""
    data = robot.model.createData()
    ids = [robot.frame_id(c.frame) for c in robot.contacts]
    places = []
    for row in q:
        pin.framesForwardKinematics(robot.model, data, row)
        places.append([data.oMf[i].translation.copy() for i in ids])
    p = np.array(places)
    return float(np.linalg.norm(p - p[0], axis=2).max())


def tool_run(tmp: Path) -> dict:
    """One run of the OP3 following the arm's tool on the two mocks."""
    (tmp / "f").mkdir(parents=True)
    (tmp / "l").mkdir()
    follower = op3_follower(tmp / "f")
    leader = omx_config(tmp / "l")
    s = run_teleop(tmp, follower, leader, TOOL_DURATION, hand=TOOL_HAND,
                   run_args=("--record", "follow.npz"))
    clean = s.code == 0 and "fault" not in s.log.lower() and "ERROR" not in s.log
    rec = load_arrays(tmp / "follow.npz")
    k = list(rec["track_names"]).index("r_hand")
    hand, ref = rec["track_position"][:, k], rec["track_reference"][:, k]
    error = np.linalg.norm(ref - hand, axis=1)
    tool = LeaderTool(leader)
    path = tool.path(s.leader)
    want = 0.5 * (path[-1][1] - path[0][1])
    moved = hand[-1] - hand[0]
    op3 = load_robot(follower)
    goal = op3.joints[0].servo.item("goal_position").address
    return {"clean": clean, "ticks": int(len(rec["valid"])),
            "invalid": int((~rec["valid"].astype(bool)).sum()),
            "soles_drift": soles_drift(op3, rec["q"]),
            "onsets": onsets(s, tool.present, goal, RIGHT_ARM),
            "tracking_max": float(error.max()), "tracking_end": float(error[-1]),
            "follow_end": float(np.linalg.norm(moved - want)),
            "leader_moved": float(np.linalg.norm(path[-1][1] - path[0][1]))}


def target_latency(tmp: Path, changes: int = 20) -> list[int]:
    """In one process (robotd.daemon.parts.leader.ToolFollower and the motion, a scripted
    leader): for each leader reading that moved the tool, the ticks until the hand's target
    took it (0: the solve of the tick that read it)."""
    (tmp / "f").mkdir(parents=True)
    (tmp / "l").mkdir()
    rig = ToolRig(op3_follower(tmp / "f"), omx_config(tmp / "l"))
    for _ in range(20):
        rig.tick()
    out, rng = [], np.random.default_rng(0)
    for _ in range(changes):
        before = rig.target()
        rig.leader.positions = rig.leader.positions + rng.uniform(-0.01, 0.01,
                                                                  len(rig.leader.joints))
        for n in range(50):
            rig.tick()
            if not np.array_equal(rig.target(), before):
                out.append(n)
                break
        for _ in range(40):  # the hand comes to rest
            rig.tick()
    return out


def tool_summary(runs: list[dict], latency: list[int]) -> dict:
    onset = np.array([x for r in runs for x in r["onsets"]])
    return {"runs": len(runs), "clean": sum(r["clean"] for r in runs),
            "ticks": sum(r["ticks"] for r in runs), "invalid": sum(r["invalid"] for r in runs),
            "soles_drift_max_mm": 1e3 * max(r["soles_drift"] for r in runs),
            "target_latency_ticks_max": max(latency) if latency else None,
            "target_latency_samples": len(latency),
            "goal_onset_samples": int(onset.size),
            "goal_onset_p50_ticks": float(np.percentile(onset, 50)) if onset.size else None,
            "goal_onset_max_ticks": int(onset.max()) if onset.size else None,
            "tracking_max_mm": 1e3 * max(r["tracking_max"] for r in runs),
            "tracking_end_mm": 1e3 * max(r["tracking_end"] for r in runs),
            "follow_end_mm": 1e3 * max(r["follow_end"] for r in runs),
            "leader_moved_mm": 1e3 * min(r["leader_moved"] for r in runs)}


def tool_markdown(t: dict) -> None:
    print("| measure | value |\n|---|---|")
    print(f"| runs (clean) | {t['runs']} ({t['clean']} clean) |")
    print(f"| planned ticks valid | {t['ticks'] - t['invalid']} of {t['ticks']} |")
    print(f"| soles' largest drift | {1e3 * t['soles_drift_max_mm']:.2g} µm |")
    print(f"| leader reading → hand target (in one process, {t['target_latency_samples']} "
          f"readings), max | {t['target_latency_ticks_max']} ticks |")
    print(f"| leader starts moving → first right-arm goal a tick away, p50 · max "
          f"({t['goal_onset_samples']} starts) | {t['goal_onset_p50_ticks']:g} · "
          f"{t['goal_onset_max_ticks']} ticks |")
    print(f"| hand − its track's reference, largest · at the end | "
          f"{t['tracking_max_mm']:.2f} mm · {1e3 * t['tracking_end_mm']:.2g} µm |")
    print(f"| at the end, hand displacement − ½ leader tool displacement (≥ "
          f"{t['leader_moved_mm']:.1f} mm of the tool) | {1e3 * t['follow_end_mm']:.2g} µm |")


def twin_result(args: argparse.Namespace, tmp: str) -> dict:
    runs = [one_run(Path(tmp) / f"run{k}", args.duration) for k in range(args.runs)]
    silent = silent_run(Path(tmp) / "silent")
    lat = np.array([x for r in runs for x in r["latency_ticks"]])
    paced = np.array([x for r in runs for x in r["paced_over_ticks"]])
    rest = np.max([r["rest_error"] for r in runs], axis=0)
    return {"runs": len(runs), "clean": sum(r["clean"] for r in runs),
            "latency_samples": int(lat.size),
            "latency_p50_ticks": float(np.percentile(lat, 50)) if lat.size else None,
            "latency_p99_ticks": float(np.percentile(lat, 99)) if lat.size else None,
            "latency_max_ticks": int(lat.max()) if lat.size else None,
            "paced_samples": int(paced.size),
            "paced_over_max_ticks": int(paced.max()) if paced.size else None,
            "rest_error": dict(zip(runs[0]["joints"], rest.tolist(), strict=True)),
            "silent_leader": silent}


def twin_markdown(result: dict) -> None:
    silent = result["silent_leader"]
    print("| measure | value |\n|---|---|")
    print(f"| runs (clean) | {result['runs']} ({result['clean']} clean) |")
    print(f"| leader-read → follower-goal latency, p50 · p99 · max ({result['latency_samples']} "
          f"readings that moved a joint) | {result['latency_p50_ticks']:g} · "
          f"{result['latency_p99_ticks']:g} · {result['latency_max_ticks']} ticks |")
    over = result["paced_over_max_ticks"] if result["paced_samples"] else "—"
    print(f"| readings a joint's speed limit paces ({result['paced_samples']}): ticks beyond "
          f"the pacing, at most | {over} |")
    for name, err in result["rest_error"].items():
        unit, f = ("mm", 1e3) if name.startswith("gripper") else ("mrad", 1e3)
        print(f"| at rest, follower − leader, {name} | {f * err:.3f} {unit} |")
    print(f"| silent leader: goals held · said once · faulted | {silent['held']} · "
          f"{silent['said_once']} · {silent['faulted']} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="teleoperation runs (default 3)")
    ap.add_argument("--duration", type=float, default=8.0, help="seconds per run (default 8)")
    ap.add_argument("--case", choices=("twin", "tool", "all"), default="all",
                    help="twin arms joint to joint, the OP3 following the arm's tool, or both")
    ap.add_argument("--markdown", action="store_true", help="the docs' tables")
    args = ap.parse_args()
    os.nice(10)
    result: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.case in ("twin", "all"):
            result.update(twin_result(args, tmp))
        if args.case in ("tool", "all"):
            runs = [tool_run(Path(tmp) / f"tool{k}") for k in range(args.runs)]
            result["tool"] = tool_summary(runs, target_latency(Path(tmp) / "latency"))
    if not args.markdown:
        print(json.dumps(result))
        return 0
    if "runs" in result:
        twin_markdown(result)
    if "tool" in result:
        print()
        tool_markdown(result["tool"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
