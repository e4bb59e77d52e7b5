"""What live targets cost the loop, on OP3 (op3_reach, 200 Hz):

- in-process: `Motion.set_target` on the right hand, a new value each time (a node streaming a
  pose), with a tick between; the set_target's time and the next tick's (which gives the compiled
  core the changed track), against a tick without a target, in ms (p50, p99, max);
- through the control socket: the daemon (Nice DAEMON_NICE) on the pty mock, and this process
  sending `target` requests at HZ for SECONDS, interleaved ROUNDS times with as long at rest;
  the loop's periods skipped per 1000 ticks in each.

Prints one JSON line: {"solver", "in_process": {"set_target_ms", "tick_after_ms", "tick_ms":
{"p50", "p99", "max"}}, "socket": {"hz", "seconds", "rounds": [[at rest, targets]],
"rest_per_1000", "targets_per_1000"}}; with --markdown a table.
Usage: targets.py [SECONDS] [--hz HZ] [--rounds N] [--daemon-nice N] [--solver native|python]
[--markdown]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import loop as loop_bench  # noqa: E402  (benchmarks/loop.py: the rig, robot file)
import ros2 as ros2_bench  # noqa: E402  (benchmarks/ros2.py: the daemon with its socket)

from robotd.protocol.client import request  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HAND = [0.1, -0.08, 0.25]  # m: about where op3_reach's right hand is (reachable: accepted)


def figures(xs: list[float]) -> dict:
    a = 1e3 * np.asarray(xs)
    return {"p50": round(float(np.median(a)), 4), "p99": round(float(np.percentile(a, 99)), 4),
            "max": round(float(a.max()), 4)}


def in_process(solver: str, n: int = 400) -> dict:
    """set_target and the tick after it, against plain ticks (a new value every time)."""
    from robotd.choreography.load import load_choreography
    from robotd.model.robot import load_robot
    from robotd.motion.motion import Motion
    from robotd.solver.params import SolverParams

    with tempfile.TemporaryDirectory() as d:
        config = Path(d) / "op3.yaml"
        config.write_text(loop_bench.robot_file(solver))
        robot = load_robot(config)
    motion = Motion(robot, load_choreography(ros2_bench.CHOREO, robot),
                    SolverParams.from_robot(robot))
    dt = 1.0 / ros2_bench.RATE
    for _ in range(300):  # past the reach: the hand at rest
        motion.step(dt)
    plain, targets, after = [], [], []
    for _ in range(n):
        t0 = time.perf_counter()
        motion.step(dt)
        plain.append(time.perf_counter() - t0)
    for k in range(n):
        value = [HAND[0], HAND[1], HAND[2] + 0.001 * (k % 16)]
        t0 = time.perf_counter()
        motion.set_target("right_hand", value, 0.5)
        t1 = time.perf_counter()
        motion.step(dt)
        t2 = time.perf_counter()
        targets.append(t1 - t0)
        after.append(t2 - t1)
    return {"set_target_ms": figures(targets), "tick_after_ms": figures(after),
            "tick_ms": figures(plain)}


def through_socket(solver: str, seconds: float, hz: float, rounds: int, nice: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        mock, proc, err = ros2_bench.daemon(tmp, solver, nice=nice)
        sock = str(tmp / "robotd.sock")
        try:
            def counters() -> tuple[int, int]:
                return ros2_bench.overruns(sock)

            per_mille = ros2_bench.per_mille
            out, sums = [], np.zeros((2, 2))
            for _ in range(max(1, rounds)):
                a = counters()
                time.sleep(seconds)
                b = counters()
                t0, k = time.monotonic(), 0
                while time.monotonic() - t0 < seconds:
                    value = [HAND[0], HAND[1], HAND[2] + 0.001 * (k % 16)]
                    reply = request(sock, {"cmd": "target", "track": "right_hand",
                                           "value": value, "duration": 0.5})
                    if not reply.get("ok"):
                        raise RuntimeError(f"target refused: {reply.get('error')}")
                    k += 1
                    time.sleep(max(0.0, t0 + k / hz - time.monotonic()))
                c = counters()
                out.append([per_mille(a, b), per_mille(b, c)])
                sums += [[b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]]
        finally:
            loop_bench.stop(mock, proc, err)
    return {"hz": hz, "seconds": seconds, "rounds": out,
            "rest_per_1000": round(1000 * sums[0, 0] / max(1, sums[0, 1]), 3),
            "targets_per_1000": round(1000 * sums[1, 0] / max(1, sums[1, 1]), 3)}


def markdown(r: dict) -> str:
    p, s = r["in_process"], r["socket"]
    rows = ["| in-process, ms | p50 | p99 | max |", "|---|---|---|---|"]
    for name, key in (("set_target", "set_target_ms"), ("the tick after it", "tick_after_ms"),
                      ("a tick without a target", "tick_ms")):
        rows.append(f"| {name} | {p[key]['p50']} | {p[key]['p99']} | {p[key]['max']} |")
    rows += ["", f"| loop: periods skipped per 1000 ticks | at rest | {s['hz']:g} targets a "
             "second |", "|---|---|---|",
             f"| all rounds | {s['rest_per_1000']} | {s['targets_per_1000']} |"]
    rows += [f"| round {k + 1} | {a} | {b} |" for k, (a, b) in enumerate(s["rounds"])]
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seconds", nargs="?", type=float, default=10.0, help="per case (10)")
    ap.add_argument("--hz", type=float, default=50.0, help="targets a second (50)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds, interleaved (3)")
    ap.add_argument("--daemon-nice", type=int, default=0,
                    help="the daemon's niceness (-10: as systemd/robotd.service; needs root)")
    ap.add_argument("--solver", choices=["native", "python"], default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    solver = args.solver or ("native" if loop_bench.native_available() else "python")
    out = {"solver": solver, "in_process": in_process(solver),
           "socket": through_socket(solver, args.seconds, args.hz, args.rounds,
                                    args.daemon_nice)}
    if args.markdown:
        print(markdown(out))
    return out


if __name__ == "__main__":
    try:
        print(json.dumps(main()))
    except RuntimeError as exc:
        sys.exit(f"targets.py: {exc}")
