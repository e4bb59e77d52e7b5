"""Publishing rates and latency of robotd's ROS 2 interfaces on OP3 against the pty mock (the
mock, the daemon and the bridge each a process of its own, 200 Hz, op3_reach then at rest):

- the DDS bridge (`robotd ros2 --attach`, Fast DDS): a plain rclpy subscriber in this process
  takes /joint_states and /diagnostics for SECONDS: their rates, and the latency from the loop's
  measured read (the tick that read the servos: each message's header stamp, the daemon's
  CLOCK_MONOTONIC moved to the wall clock) to this subscriber, in ms and in publish periods;
- the zenoh node (`network.enabled`, in the daemon): a zenoh peer takes joint_states and
  diagnostics for SECONDS: their rates.

Prints one JSON line: {"solver", "publish_rate_hz", "dds": {"joint_states_hz",
"joint_states_error_percent", "diagnostics_hz", "latency_ms": {"p50", "p99", "max", "n"},
"latency_p99_periods", "flood": {"quiet_overruns_per_1000", "control_overruns_per_1000",
"flood_overruns_per_1000", "rounds", "flood_hz"}}, "zenoh": {"joint_states_hz",
"joint_states_error_percent", "diagnostics_hz"}}; with --markdown a table.
Usage: ros2.py [SECONDS] [--rate HZ] [--solver native|python] [--bridge-nice N] [--daemon-nice N]
[--flood-hz HZ] [--flood-rounds N] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import loop as loop_bench  # noqa: E402  (benchmarks/loop.py: the rig, robot file)

from robotd.protocol.client import request  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CHOREO = ROOT / "configs" / "choreography" / "op3_reach.yaml"
RATE = 200.0


def percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


def rate_of(times: list[float]) -> float | None:
    return None if len(times) < 2 else (len(times) - 1) / (times[-1] - times[0])


def wait_running(sock: Path, tmp: Path) -> None:
    deadline = time.monotonic() + loop_bench.STARTUP_SECONDS
    while time.monotonic() < deadline:
        try:
            st = request(str(sock), {"cmd": "status"})
            if st.get("state") == "running" and (st.get("t") or 0) > 1.0:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.1)
    raise loop_bench.StartupError(f"robotd did not get to running: {loop_bench.last_error(tmp)}")


def daemon(tmp: Path, solver: str, network: str = "", nice: int = 0):
    """OP3 on the mock at 200 Hz, with the tests' reply window (0.5 s) and adapter latency
    (20 ms): on a shared machine the mock, in another process, may not run for a while, and
    this benchmark is about the ROS 2 side, not the bus. `nice`: the daemon's and the mock's
    niceness (-10: as systemd/robotd.service runs the daemon)."""
    config = tmp / "op3.yaml"
    text = loop_bench.robot_file(solver)
    text = text.replace("start: {ramp_velocity: 0.5}", "start: {ramp_velocity: 2.0}\n  "
                        "fault: {reply_window: 0.5}").replace("latency_timer: 1\n",
                                                              "latency_timer: 20\n")
    config.write_text(text + network)
    mock, proc, err = loop_bench.start(config, tmp, CHOREO, RATE, nice=nice)
    try:
        wait_running(tmp / "robotd.sock", tmp)
    except BaseException:
        loop_bench.stop(mock, proc, err)
        raise
    return mock, proc, err


def dds(seconds: float, rate: float, solver: str, bridge_nice: int = 10,
        daemon_nice: int = 0, flood_hz: float = 0.0, flood_rounds: int = 3) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(env)
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        mock, proc, err = daemon(tmp, solver, nice=daemon_nice)
        bridge = subprocess.Popen([sys.executable, "-m", "robotd", "ros2", "--attach",
                                   str(tmp / "robotd.sock"), "--rate", str(rate),
                                   "--nice", str(bridge_nice)], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rclpy.init()
        node = rclpy.create_node("robotd_bench")
        states: list[tuple[float, float]] = []  # (received, stamp), wall clock
        diags: list[float] = []
        node.create_subscription(JointState, "joint_states", lambda m: states.append(
            (time.time(), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)), 100)
        node.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: diags.append(time.time()), 10)
        try:
            t0 = time.monotonic()
            while not states and time.monotonic() - t0 < 60:
                rclpy.spin_once(node, timeout_sec=0.1)
            states.clear()
            diags.clear()
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                rclpy.spin_once(node, timeout_sec=0.01)
            window = states[:]
            flood = flood_case(node, tmp / "robotd.sock", min(seconds, FLOOD_SECONDS), flood_hz,
                               flood_rounds)
        finally:
            node.destroy_node()
            rclpy.shutdown()
            bridge.terminate()
            bridge.wait(timeout=30)
            loop_bench.stop(mock, proc, err)
    states = window
    lat = [1e3 * (r - s) for r, s in states]
    hz = rate_of([s for _, s in states])
    return {"joint_states_hz": None if hz is None else round(hz, 3),
            "joint_states_error_percent": None if hz is None else
            round(100 * (hz - rate) / rate, 3),
            "diagnostics_hz": None if rate_of(diags) is None else round(rate_of(diags), 3),
            "latency_ms": {"p50": round(percentile(lat, 50), 2), "p99": round(
                percentile(lat, 99), 2), "max": round(max(lat), 2), "n": len(lat)} if lat else
            None, "latency_p99_periods": round(percentile(lat, 99) * rate / 1e3, 3)
            if lat else None, "flood": flood}


FLOOD_SECONDS = 10.0


def overruns(sock: Path | str) -> tuple[int, int]:
    """The daemon's (overruns, ticks) so far, from its status."""
    st = request(str(sock), {"cmd": "status"})
    return int(st.get("overruns") or 0), int(st.get("ticks") or 0)


def per_mille(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Periods skipped per 1000 ticks between two `overruns` readings."""
    return round(1000 * (b[0] - a[0]) / max(1, b[1] - a[1]), 3)


def flood_case(node, sock: Path, seconds: float, flood_hz: float = 0.0,
               flood_rounds: int = 3) -> dict:
    """The loop's overruns (periods skipped) per 1000 ticks over `seconds` each: at rest; while
    this process publishes PoseStamped as fast as it can to a topic nobody takes (the cost of
    the flood's sender on this machine, the control); and while it floods the bridge's target
    topic (serialized once); `flood_hz`: at that rate (0: as fast as this process can). The three
    cases are repeated `flood_rounds` times, interleaved; the figures are over all rounds, and
    `rounds` has each round's [at rest, control, flood]."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    def counters() -> tuple[int, int]:
        return overruns(sock)

    pub = node.create_publisher(PoseStamped, "robotd/target/right_hand", 10)
    nobody = node.create_publisher(PoseStamped, "robotd_bench/nobody", 10)
    t0 = time.monotonic()
    while pub.get_subscription_count() == 0 and time.monotonic() - t0 < 30:
        rclpy.spin_once(node, timeout_sec=0.1)
    msgs = []
    for i in range(16):
        m = PoseStamped()
        m.header.frame_id = "robotis_op3/r_hand"  # about where the hand is: it stays reachable
        m.pose.position.x, m.pose.position.z = 0.001 * (i % 4), 0.001 * (i % 3)
        m.pose.orientation.w = 1.0
        msgs.append(serialize_message(m))
    def flood(publisher) -> int:
        sent = 0
        t0 = time.monotonic()
        while (now := time.monotonic()) - t0 < seconds:
            if flood_hz and sent >= (now - t0) * flood_hz:
                time.sleep(min(0.001, sent / flood_hz - (now - t0)))
                continue
            publisher.publish(msgs[sent % 16])
            sent += 1
        return sent

    totals = {"quiet": [0, 0], "control": [0, 0], "flood": [0, 0]}
    rounds, sent = [], 0
    for _ in range(max(1, flood_rounds)):  # interleaved: the machine's own noise hits each case
        a = counters()
        time.sleep(seconds)
        b = counters()
        flood(nobody)
        c = counters()
        sent += flood(pub)
        d = counters()
        rounds.append([per_mille(a, b), per_mille(b, c), per_mille(c, d)])
        for name, (x, y) in zip(totals, [(a, b), (b, c), (c, d)], strict=True):
            totals[name][0] += y[0] - x[0]
            totals[name][1] += y[1] - x[1]

    def total(name: str) -> float:
        return round(1000 * totals[name][0] / max(1, totals[name][1]), 3)

    return {"quiet_overruns_per_1000": total("quiet"),
            "control_overruns_per_1000": total("control"),
            "flood_overruns_per_1000": total("flood"),
            "rounds": rounds,
            "flood_hz": round(sent / (seconds * len(rounds)))}


def zenoh_node(seconds: float, rate: float, solver: str) -> dict:
    import socket

    import zenoh

    from robotd.network.zconfig import zenoh_config

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        mock, proc, err = daemon(tmp, solver, f"network:\n  enabled: true\n  listen: "
                                               f"[{endpoint}]\n  connect: []\n  publish_rate: "
                                               f"{rate}\n")
        times: dict[str, list[float]] = {"joint_states": [], "diagnostics": []}
        z = zenoh.open(zenoh_config({"mode": "peer", "scouting/multicast/enabled": False,
                                     "listen/endpoints": [], "connect/endpoints": [endpoint]}))

        def on(sample) -> None:
            key = str(sample.key_expr)
            for name, ts in times.items():
                if key.startswith(f"0/{name}/"):
                    ts.append(time.monotonic())

        sub = z.declare_subscriber("0/**", on)
        try:
            t0 = time.monotonic()
            while not times["joint_states"] and time.monotonic() - t0 < 60:
                time.sleep(0.1)
            for ts in times.values():
                ts.clear()
            time.sleep(seconds)
        finally:
            sub.undeclare()
            z.close()
            loop_bench.stop(mock, proc, err)
    hz = rate_of(times["joint_states"])
    dz = rate_of(times["diagnostics"])
    return {"joint_states_hz": None if hz is None else round(hz, 3),
            "joint_states_error_percent": None if hz is None else
            round(100 * (hz - rate) / rate, 3),
            "diagnostics_hz": None if dz is None else round(dz, 3)}


def markdown(r: dict) -> str:
    d, z = r["dds"], r["zenoh"]
    lat = d["latency_ms"] or {}
    return "\n".join([
        f"| interface | joint_states (for {r['publish_rate_hz']:g} Hz) | error | "
        "diagnostics | read → subscriber p50 / p99 / max |",
        "|---|---|---|---|---|",
        f"| DDS bridge (Fast DDS) | {d['joint_states_hz']} Hz | "
        f"{d['joint_states_error_percent']} % | {d['diagnostics_hz']} Hz | {lat.get('p50')} / "
        f"{lat.get('p99')} / {lat.get('max')} ms ({d['latency_p99_periods']} periods at p99, "
        f"n {lat.get('n')}) |",
        f"| zenoh node | {z['joint_states_hz']} Hz | {z['joint_states_error_percent']} % | "
        f"{z['diagnostics_hz']} Hz | — |", "",
        "| loop: periods skipped per 1000 ticks | at rest | the same sender, to no one | "
        f"PoseStamped flood at {d['flood']['flood_hz']} Hz into the bridge |",
        "|---|---|---|---|",
        f"| DDS bridge | {d['flood']['quiet_overruns_per_1000']} | "
        f"{d['flood']['control_overruns_per_1000']} | "
        f"{d['flood']['flood_overruns_per_1000']} |",
        *(f"| round {k + 1} | {q} | {c} | {f} |"
          for k, (q, c, f) in enumerate(d["flood"]["rounds"]))])


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seconds", nargs="?", type=float, default=30.0, help="per case (30)")
    ap.add_argument("--rate", type=float, default=20.0, help="publish rate (20 Hz)")
    ap.add_argument("--solver", choices=["native", "python"], default=None)
    ap.add_argument("--bridge-nice", type=int, default=10,
                    help="the bridge's niceness, its --nice (10, its default: below the loop; "
                         "0: this process's)")
    ap.add_argument("--daemon-nice", type=int, default=0,
                    help="the daemon's niceness (-10: as systemd/robotd.service runs it; "
                         "needs root)")
    ap.add_argument("--flood-hz", type=float, default=0.0,
                    help="the target flood's rate (0: as fast as this process can send)")
    ap.add_argument("--flood-rounds", type=int, default=3,
                    help="rounds of the three flood cases (at rest, control, flood), interleaved "
                         "(3)")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    solver = args.solver or ("native" if loop_bench.native_available() else "python")
    out = {"solver": solver, "publish_rate_hz": args.rate,
           "zenoh": zenoh_node(args.seconds, args.rate, solver),
           "bridge_nice": args.bridge_nice, "daemon_nice": args.daemon_nice,
           "dds": dds(args.seconds, args.rate, solver, args.bridge_nice, args.daemon_nice,
                      args.flood_hz, args.flood_rounds)}
    if args.markdown:
        print(markdown(out))
    return out


if __name__ == "__main__":
    try:
        print(json.dumps(main()))
    except RuntimeError as exc:
        sys.exit(f"ros2.py: {exc}")
