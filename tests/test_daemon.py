"""The daemon end to end: `robotd mockbus` and `robotd run` as separate processes on a pty,
driven through the control socket as a user would.

Nothing here assumes the loop keeps its rate (a loaded machine makes it overrun): waits are on
what the daemon reports (its state, its motion time, its tick count), with hang guards far above
any run; faults are injected relative to the first torque-on, not to the mock's start. Rates
are measured in benchmarks/."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robotd.bus.mock import MockBus
from robotd.daemon.loop import EXIT_TORQUE_UNKNOWN
from robotd.model import load_robot
from robotd.protocol.client import request_raw
from tests.conftest import CONFIGS, ROOT
from tests.support.daemon import HANG, Rig
from tests.support.goal_speed import fastest

pytestmark = pytest.mark.slow


def test_start_ramp_run_target_record_and_stop(rig_factory, tmp_path):
    rig = rig_factory()
    rig.wait_ready()
    st = rig.wait_state("running")
    assert st["servos"] and len(st["servos"]) == 20 and st["valid"]
    rig.wait_status(lambda s: s["t"] >= 2.0, "2 s of motion")
    reply = rig.ctl(cmd="target", track="right_hand", value=[0.03, 0.0, 0.03], duration=0.5)
    assert reply["ok"], reply
    rec = tmp_path / "rec.npz"
    assert rig.ctl(cmd="record", action="start", file=str(rec))["ok"]
    # 1.5 s of motion time (the target's 0.5 s and 1 s to settle): 300 ticks at 200 Hz on
    # time, fewer when a loaded machine makes ticks late (each steps over the time that passed)
    rig.wait_status(lambda s: s["t"] >= reply["t"] + 1.5, "the target and 1 s more")
    stopped = rig.ctl(cmd="record", action="stop")
    assert stopped["ok"] and stopped["ticks"] > 0, (stopped, rig.output())
    status = rig.ctl(cmd="status")
    for key in ("state", "rate_hz", "jitter_p99_ms", "overruns", "solver_p99_ms", "zmp",
                "valid", "servos", "ticks"):
        assert key in status
    knee = next(s for s in status["servos"] if s["joint"] == "l_knee")
    assert 0.05 < abs(knee["planned_torque"]) < 4.1  # the knee carries the body, below stall
    assert abs(knee["goal"] - knee["planned"]) > 0.01  # the lead that holds it up
    assert status["tracks"]["right_hand"] < 0.005  # the live target was reached
    rig.pump()
    assert any("WATCHDOG=1" in m for m in rig.messages)
    assert rig.stop() == 0

    with np.load(rec) as f:
        assert f["goal"].shape[1] == 20 and f["valid"].all() and len(f["t"]) == stopped["ticks"]
        # every tick from the record's start to its stop: the target's motion and the wait after
        # (the status's t is the last tick's end: a late last tick ends its step after it)
        t = f["t"]
        assert np.all(np.diff(t) > 0)
        assert t[0] <= reply["t"] + 0.5 and t[-1] >= reply["t"] + 1.4, (reply["t"], t[0], t[-1])
        assert f["torque"].shape == f["goal"].shape and np.isfinite(f["torque"]).all()

    robot = load_robot(rig.config)
    ev = rig.events()
    writes = [e for e in ev if e.get("inst") == "sync_write" and e["addr"] == 116]
    torque_on = next(i for i, e in enumerate(ev) if e.get("item") == "torque_enable"
                     and e["value"] == 1)
    first_write = next(i for i, e in enumerate(ev) if e.get("inst") == "sync_write")
    assert first_write < torque_on, "torque on only after goal = present"
    # The first goal is the present position (clipped into range): no jump at torque-on.
    start = MockBus.from_table({j.id: j.servo for j in robot.joints})
    for j in robot.joints:
        present = start.servos[j.id].position
        lo, hi = sorted(j.servo.rad_to_ticks(x, j.direction, j.offset) for x in
                        (j.lower, j.upper))
        assert abs(writes[0]["values"][str(j.id)] - min(max(present, lo), hi)) <= 1, j.name
    # No goal ever jumps: not when the ramp hands over to the motion (its first goals carry the
    # servos' lead, and the ramp ends there), not anywhere else. The ramp moves 2 rad/s (10 mrad
    # a tick), the motion less: never 4 rad/s over the time that passed (a tick the loop was
    # held up for is made up on the next one, at the same speed).
    ticks_per_rad = {j.id: abs(j.servo.rad_to_ticks(1.0, j.direction, j.offset)
                               - j.servo.rad_to_ticks(0.0, j.direction, j.offset))
                     for j in robot.joints}
    times = [w["t"] for w in writes]
    for j in robot.joints:
        seq = [w["values"][str(j.id)] / ticks_per_rad[j.id] for w in writes]
        assert fastest(times, seq, 0.005) < 4.0, j.name
    # Every goal ever written is inside its range.
    for j in robot.joints:
        lo, hi = sorted(j.servo.rad_to_ticks(x, j.direction, j.offset) for x in
                        (j.lower, j.upper))
        assert all(lo <= w["values"][str(j.id)] <= hi for w in writes), j.name
    # One sync write per tick (counted, never timed: a loaded machine makes the loop skip ticks,
    # never burst): from torque-on, every tick's write is followed by that tick's one read
    # request, and there are at least as many writes as ticks the daemon reported.
    cycle = [e["inst"] for e in ev[torque_on:] if e.get("inst") in ("sync_write",
                                                                     "fast_sync_read")]
    assert cycle[0] == "sync_write" and cycle[-1] == "sync_write"
    assert all(a != b for a, b in zip(cycle, cycle[1:], strict=False)), "one write, one read"
    assert len(writes) >= status["ticks"] + 1 > 600
    # Torque as configured (stop.torque: off) at exit.
    last = {}
    for e in ev:
        if e.get("item") == "torque_enable":
            last[e["id"]] = e["value"]
    assert set(last) == set(range(1, 21)) and not any(last.values())


def test_silent_servo_faults_and_the_process_survives(rig_factory):
    rig = rig_factory(mock_args=["--silent", "7:+4.0"])  # 4 s after the torque came on
    st = rig.wait_state("faulted")
    assert "servo 7 (r_hip_yaw)" in st["reason"]
    ticks = st["ticks"]
    rig.wait_status(lambda s: s["ticks"] > ticks + 50, "the loop running on")
    assert rig.daemon.poll() is None
    assert rig.ctl(cmd="shutdown")["ok"]
    # Servo 7 never confirms its torque off: the exit status says so.
    assert rig.stop() == EXIT_TORQUE_UNKNOWN


def test_hardware_error_then_reboot_and_resume(rig_factory):
    rig = rig_factory(mock_args=["--overload", "12:+4.0"])
    st = rig.wait_state("faulted")
    assert "servo 12 (l_hip_pitch) hardware error: overload" in st["reason"]
    reply = rig.ctl(cmd="reboot", id=12)
    assert reply["ok"] and reply["hardware_error"] == [], reply
    assert rig.ctl(cmd="resume")["ok"]
    rig.wait_state("running")
    assert rig.stop() == 0


def test_bus_gone_and_back(rig_factory):
    rig = rig_factory(mock_args=["--vanish", "+4.0:2.0"])
    st = rig.wait_state("faulted")
    assert "bus gone" in st["reason"]
    rig.wait_state("running")  # reopened and ramped back by itself
    assert rig.stop() == 0


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    """One daemon running the reach for the tests that leave it as they found it (running the
    same motion: bad input, a second daemon refused); at the end it stops with status 0."""
    rig = Rig(tmp_path_factory.mktemp("running"))
    try:
        rig.wait_ready()
        rig.wait_state("running")
        yield rig
        assert rig.stop() == 0
    finally:
        rig.kill()


def test_socket_rejects_bad_input_and_the_loop_keeps_running(running):
    rig = running
    bad = [{"cmd": "target", "track": "right_hand", "value": [float("nan"), 0, 0]},
           {"cmd": "target", "track": "right_hand", "value": [1e400, 0, 0]},
           {"cmd": "target", "track": "nope", "value": [0, 0, 0]},
           {"cmd": "target", "track": "right_hand", "value": [0, 0]},
           {"cmd": "fly"}, {"cmd": "reboot", "id": "x"}, {"cmd": "status", "extra": 1}, [1, 2]]
    for payload in bad:
        reply = _raw(rig, payload)  # as sent (robotctl itself refuses NaN before sending)
        assert reply["ok"] is False and reply["error"], payload
    for line in (b"not json\n", b"{\"cmd\": \n", b"\xff\xfe\n", b"x" * 70000 + b"\n", b"\n",
                 b"   \n"):
        reply = _raw_bytes(rig, line)
        assert reply["ok"] is False
    _fuzz(rig)
    st = rig.ctl(cmd="status")
    assert st["state"] == "running" and st["valid"]
    assert rig.daemon.poll() is None  # (it stops with status 0: the fixture's end)


def _raw(rig: Rig, payload) -> dict:
    return _raw_bytes(rig, json.dumps(payload).encode() + b"\n")


def _raw_bytes(rig: Rig, data: bytes) -> dict:
    return request_raw(str(rig.sock), data)


def _fuzz(rig: Rig) -> None:
    @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck),
              derandomize=True)  # the same inputs in every CI run of this process-level test
    @given(st.one_of(st.binary(min_size=1, max_size=200).filter(lambda b: b"\n" not in b),
                     st.dictionaries(st.sampled_from(["cmd", "track", "value", "id", "file",
                                                      "action", "on", "duration", "x"]),
                                     st.one_of(st.none(), st.booleans(), st.integers(),
                                               st.floats(), st.text(max_size=10),
                                               st.lists(st.floats(), max_size=4)),
                                     max_size=4).map(lambda d: json.dumps(d).encode())))
    def fuzz(line):
        if any(word in line for word in (b"shutdown", b"torque", b"load", b"reboot", b"pause",
                                         b"hold", b"record")):
            return  # valid commands that change the state are tested on their own
        reply = _raw_bytes(rig, line + b"\n")
        assert isinstance(reply, dict) and "ok" in reply

    fuzz()


def test_two_daemons_on_one_port(running, tmp_path):
    rig = running
    other = subprocess.run(
        [sys.executable, "-m", "robotd", "run", "--config", str(rig.config), "--port",
         str(rig.link), "--socket", str(tmp_path / "other.sock")],
        capture_output=True, text=True, timeout=HANG, cwd=ROOT)
    assert other.returncode == 2
    assert "is in use by" in other.stderr and f"pid {rig.daemon.pid} (" in other.stderr
    assert rig.daemon.poll() is None
    # (it stops with status 0 at the fixture's end)


def test_missing_port_is_one_line(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "robotd", "run", "--config", str(CONFIGS / "op3.yaml"),
         "--port", "/dev/ttyUSB_nope", "--socket", str(tmp_path / "s.sock")],
        capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2
    errors = [x for x in out.stderr.splitlines() if "error" in x]
    assert errors == ["error   cannot open /dev/ttyUSB_nope: no such device "
                      "(is the USB adapter plugged in?)"]
    assert "Traceback" not in out.stderr


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
def test_systemd_unit_verifies(tmp_path):
    unit = (ROOT / "systemd" / "robotd.service").read_text().replace(
        "/opt/robotd/.venv/bin/robotd", str(Path(sys.executable).with_name("robotd")))
    path = tmp_path / "robotd.service"
    path.write_text(unit)
    out = subprocess.run(["systemd-analyze", "verify", str(path)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "Type=notify" in unit and "WatchdogSec=" in unit and "dialout" in unit
