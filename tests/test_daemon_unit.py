"""The loop in-process (mock bus through MockPort): guards that a separate process cannot easily
provoke."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from robotd.bus.dynamixel import DynamixelBus
from robotd.bus.mock import MockBus, MockPort
from robotd.choreography import load_choreography
from robotd.daemon import Daemon
from robotd.daemon.notify import Notifier
from robotd.model import load_robot
from tests.conftest import CONFIGS


@pytest.fixture
def running():
    robot = load_robot(CONFIGS / "op3.yaml")
    robot.config.control.start.ramp_velocity = 4.0
    mock = MockBus.from_table({j.id: j.servo for j in robot.joints}, baudrate=2_000_000)
    bus = DynamixelBus(robot.joints, MockPort(mock), 2_000_000)
    daemon = Daemon(robot, bus, load_choreography(CONFIGS / "choreography" / "op3_reach.yaml",
                                                  robot), notifier=Notifier({}))
    thread = threading.Thread(target=daemon.run, daemon=True)
    thread.start()
    t0 = time.monotonic()
    while daemon.state != "running" and time.monotonic() - t0 < 30:
        time.sleep(0.02)
    assert daemon.state == "running"
    yield robot, mock, daemon
    daemon.request_stop()
    thread.join(timeout=30)
    assert not thread.is_alive()


def _goal_ticks(mock):
    return {i: s.get("goal_position") for i, s in mock.servos.items()}


def test_non_finite_solver_result_holds_the_last_goals_and_faults(running):
    robot, mock, daemon = running
    real_step = daemon.motion.step

    def broken():
        tick = real_step()
        tick.solution.a[:] = np.nan
        return tick

    time.sleep(0.2)
    daemon.motion.step = broken
    t0 = time.monotonic()
    while daemon.state != "faulted" and time.monotonic() - t0 < 5:
        time.sleep(0.01)
    assert daemon.state == "faulted" and "non-finite" in daemon.reason
    held = _goal_ticks(mock)
    time.sleep(0.3)
    assert _goal_ticks(mock) == held  # the last valid goals, unchanged
    for j in robot.joints:
        lo, hi = sorted(j.servo.rad_to_ticks(x, j.direction, j.offset) for x in
                        (j.lower, j.upper))
        assert lo <= held[j.id] <= hi


def test_solver_exception_faults_instead_of_killing_the_loop(running):
    _, _, daemon = running

    def boom():
        raise np.linalg.LinAlgError("SVD did not converge")

    daemon.motion.step = boom
    t0 = time.monotonic()
    while daemon.state != "faulted" and time.monotonic() - t0 < 5:
        time.sleep(0.01)
    assert daemon.state == "faulted" and "LinAlgError" in daemon.reason


def test_pause_hold_resume_and_live_target(running):
    """Pause stops the choreography's clock while the solver keeps the body balanced and brings
    it to rest (goals still streamed, velocities decaying to zero, contacts held); hold freezes
    the goals themselves; resume continues the choreography from where it stopped."""
    robot, mock, daemon = running
    time.sleep(0.3)  # in the middle of the reach: the arm is moving
    moving = np.abs(daemon.motion.v).max()
    assert moving > 0.2
    assert daemon.submit("pause", {})["state"] == "paused"
    t = daemon.motion.t
    time.sleep(0.8)
    assert daemon.motion.t == t  # the choreography clock stops
    assert np.abs(daemon.motion.v).max() < 0.1 * moving, "the solver brought the body to rest"
    sol = daemon.solution
    assert sol.valid and max(sol.track_errors[c.name] for c in robot.contacts) < 1e-3
    refused = daemon.submit("target", {"track": "right_hand", "value": [0.02, 0, 0.0]})
    assert refused["ok"] is False and "paused" in refused["error"]
    assert daemon.submit("resume", {})["state"] == "running"
    time.sleep(0.2)
    assert daemon.motion.t > t + 0.1
    reply = daemon.submit("target", {"track": "right_hand", "value": [0.02, 0, 0.0],
                                     "duration": 0.3})
    assert reply["ok"], reply
    time.sleep(1.2)
    assert daemon.status()["tracks"]["right_hand"] < 0.005
    assert daemon.submit("hold", {})["state"] == "holding"
    held = _goal_ticks(mock)
    time.sleep(0.3)
    assert _goal_ticks(mock) == held  # hold: the goals themselves are frozen
    bad = daemon.submit("target", {"track": "right_hand", "value": [float("nan"), 0, 0]})
    assert bad["ok"] is False
    assert daemon.submit("resume", {})["state"] == "running"
