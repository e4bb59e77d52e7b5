"""`robotd ros2 --attach SOCKET` against a real ROS 2 node: robotd on the pty mock, the bridge,
and a plain rclpy node (tests/support/ros2_peer.py, nothing of robotd in it) in processes of
their own, over Fast DDS on this host only, in a ROS domain of this test's own. The peer checks
names, ranges, stamps, the latched description, diagnostics, a target in a named frame moving the
hand (forward kinematics on the description it received), bad targets, a 10 kHz flood and the
services, a service call while faulted among them. Rates and latencies are in benchmarks/ros2.py.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.support.daemon import HANG, Rig, fast_config

pytestmark = pytest.mark.skipif(importlib.util.find_spec("rclpy") is None,
                                reason="ROS 2's rclpy is not installed (robotd[ros2])")

def ros_env() -> dict[str, str]:
    """This host only, and a domain of this process's own (other suites may run beside)."""
    return dict(os.environ, ROS_DOMAIN_ID=str(100 + os.getpid() % 100),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")


def thread_niceness(pid: int) -> dict[str, int]:
    """Each thread's name (with its id) → its niceness, from /proc (proc(5): field 19)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):
            stat = (task / "stat").read_text()
            name = stat[stat.index("(") + 1:stat.rindex(")")]
            out[f"{name}#{task.name}"] = int(stat[stat.rindex(")") + 2:].split()[16])
    return out


def test_a_real_ros2_node_sees_the_robot(tmp_path: Path):
    daemon = Rig(tmp_path, config=fast_config(tmp_path, solver="native"),  # the default solver
                 notify=False, trace=False)
    bridge = None
    try:
        st = daemon.wait_status(lambda s: s["state"] == "running" and s["t"] >= 1.2,
                                "1.2 s of motion")
        joints = [s["joint"] for s in st["servos"]]
        bridge_log = open(tmp_path / "bridge.log", "w")  # noqa: SIM115
        bridge = subprocess.Popen(
            [sys.executable, "-m", "robotd", "ros2", "--attach", str(daemon.sock)],
            stdout=bridge_log, stderr=subprocess.STDOUT, env=ros_env(), cwd=ROOT)
        peer = subprocess.run(
            [sys.executable, str(ROOT / "tests" / "support" / "ros2_peer.py"),
             json.dumps(joints), "r_hand", "body_link", "right_hand", "robotis_op3/"],
            capture_output=True, text=True, timeout=HANG, env=ros_env(), cwd=ROOT)
        lines = [x for x in peer.stdout.splitlines() if x.startswith("{")]
        assert lines, (peer.stdout, peer.stderr, (tmp_path / "bridge.log").read_text())
        out = json.loads(lines[-1])
        assert out["ok"], (out.get("trace"), (tmp_path / "bridge.log").read_text())
        assert out["meshes"] == 0  # op3.yaml is an inline tree: no meshes (see test_network)
        assert 0.8 < out["diagnostics_gap_s"] < 1.2
        assert out["hand_error_after_m"] < 0.4 * out["hand_error_before_m"], out
        start, aim, reached = out["trajectory_l_el"]
        assert abs(reached - aim) < 0.5 * abs(aim - start), out["trajectory_l_el"]
        assert "no_such_joint" in out["trajectory_refusal"], out["trajectory_refusal"]
        garbage = out["garbage_refusals"]
        assert len(garbage) == 1 and "not a geometry_msgs/PoseStamped in CDR" in garbage[0], garbage
        frame, nan, zero = out["refusals"]
        assert "nope_link" in frame and "no such frame" in frame, frame
        assert "not finite" in nan and "zero quaternion" in zero, (nan, zero)
        assert out["flood_hz"] > 2_000, out
        (tmp_path / "peer.json").write_text(json.dumps(out))
        assert out["pause"] == [True, "paused"] and out["resume"][0], out
        assert out["torque_off"][0], out
        assert not out["hold_while_faulted"][0] and out["hold_while_faulted"][1], out
        assert "\n" not in out["hold_while_faulted"][1]
        assert daemon.daemon.poll() is None
        # the bridge's targets (a connection each) are logged one line a while, with a count
        targets = [x for x in daemon.output().splitlines() if "command target" in x]
        assert 1 <= len(targets) <= 5, targets[:10]
        # below the loop: every thread of the bridge, the middleware's receivers among them
        nice = thread_niceness(bridge.pid)
        assert any(name.startswith("dds.") for name in nice), nice
        assert min(nice.values()) >= 10, nice
        assert daemon.stop() == 0
        bridge.wait(timeout=HANG)  # the daemon's stream ended: the bridge stops by itself
        assert bridge.returncode == 0, (tmp_path / "bridge.log").read_text()
        log = (tmp_path / "bridge.log").read_text()
        assert "Traceback" not in log, log
    finally:
        if bridge is not None and bridge.poll() is None:
            bridge.kill()
            bridge.wait(timeout=HANG)
        daemon.kill()
