"""The loop in-process (mock bus through MockPort), on its virtual clock: guards that a separate
process cannot easily provoke. Every wait is on the daemon's own time ("after 0.8 s of daemon
time"), never a wall-clock sleep: the machine being busy changes nothing but how long it takes."""

from __future__ import annotations

import io
import json
import threading
from collections.abc import Callable

import numpy as np
import pytest

from robotd.bus.dynamixel import DynamixelBus
from robotd.bus.mock import MockBus, MockPort, SteppingClock
from robotd.choreography import Choreography, load_choreography
from robotd.daemon import Daemon
from robotd.daemon.clock import VirtualClock
from robotd.daemon.notify import Notifier
from robotd.model import load_robot
from robotd.model.robot import Robot
from tests.conftest import CONFIGS

HANG_GUARD = 300.0  # s of wall time before a test gives up on the loop (a hang, not a slow run)


class VirtualRig:
    """Daemon + DynamixelBus + MockPort + MockBus in this process, on one VirtualClock that the
    test drives (the loop, the servos' motion and the trace's times); the mock's trace (JSON
    lines) kept in memory."""

    def __init__(self, robot: Robot, choreography: Choreography,
                 place: Callable[[MockBus], None] | None = None):
        b = robot.config.bus
        self.robot = robot
        self.clock = VirtualClock()
        self.clock.hold()
        self.trace = io.StringIO()
        self.mock = MockBus.from_table({j.id: j.servo for j in robot.joints},
                                       baudrate=b.baudrate, clock=self.clock.now,
                                       trace=self.trace)
        if place is not None:
            place(self.mock)
        # The wire on a stepping clock too: replies and packet timeouts come after as many of the
        # SDK's polls, whatever the machine is doing.
        self.port = MockPort(self.mock, clock=SteppingClock())
        self.bus = DynamixelBus(robot.joints, self.port, b.baudrate, b.protocol,
                                clock=self.clock.now)
        self.daemon = Daemon(robot, self.bus, choreography, notifier=Notifier({}),
                             clock=self.clock)
        self.exit_code: int | None = None
        self.thread = threading.Thread(target=self._run, daemon=True, name="virtual-loop")
        self.thread.start()

    def _run(self) -> None:
        self.exit_code = self.daemon.run()

    def run_for(self, seconds: float) -> float:
        """Let `seconds` of daemon time pass (every tick in them done); the daemon time then."""
        return self.clock.run_for(seconds, timeout=HANG_GUARD, alive=self.thread.is_alive)

    def wait_state(self, state: str, within: float) -> float:
        """Run tick by tick until the daemon is in `state`, at most `within` s of daemon time."""
        end = self.clock.now() + within
        while self.daemon.state != state:
            assert self.clock.now() < end, (f"state {self.daemon.state} "
                                            f"({self.daemon.reason}), wanted {state}")
            self.run_for(self.daemon.period)
        return self.clock.now()

    def ask(self, name: str, **args) -> dict:
        """A command through the loop's queue, as the socket sends it; answered within ticks."""
        replies: list[dict] = []
        self.daemon.post(name, args, replies.append)
        for _ in range(20):
            if replies:
                return replies[0]
            self.run_for(self.daemon.period)
        raise AssertionError(f"no reply to {name} within 20 ticks")

    def events(self) -> list[dict]:
        return [json.loads(x) for x in self.trace.getvalue().splitlines() if x.strip()]

    def stop(self) -> int | None:
        self.daemon.request_stop()
        self.clock.release()
        self.thread.join(timeout=HANG_GUARD)
        assert not self.thread.is_alive(), "the loop did not stop"
        return self.exit_code


@pytest.fixture
def running():
    robot = load_robot(CONFIGS / "op3.yaml")
    robot.config.control.start.ramp_velocity = 4.0
    rig = VirtualRig(robot, load_choreography(CONFIGS / "choreography" / "op3_reach.yaml",
                                              robot))
    try:
        rig.wait_state("running", within=30.0)
        yield robot, rig.mock, rig.daemon, rig
    finally:
        rig.stop()  # the loop ends (its exit status is the tests' own business)


def _goal_ticks(mock):
    return {i: s.get("goal_position") for i, s in mock.servos.items()}


def test_one_sync_write_and_one_read_per_tick_the_daemon_ran(running):
    """Counted, not timed: every tick the daemon says it ran wrote the goals once (plus the one
    goal = present before torque-on) and asked for the positions once; 1 s of daemon time is
    rate × 1 s ticks (the virtual clock never overruns)."""
    _, _, daemon, rig = running
    ticks0 = daemon.stats.ticks
    writes0 = sum(e.get("inst") == "sync_write" for e in rig.events())
    rig.run_for(1.0)
    ticks = daemon.stats.ticks - ticks0
    ev = rig.events()
    writes = sum(e.get("inst") == "sync_write" for e in ev)
    reads = sum(e.get("inst") == "fast_sync_read" for e in ev)
    assert abs(ticks - round(1.0 / daemon.period)) <= 1, ticks
    assert writes - writes0 == ticks
    assert writes == daemon.stats.ticks + 1  # and the goal = present of the bring-up
    assert reads == daemon.stats.ticks + 1, (reads, daemon.stats.ticks)  # + the bring-up read
    assert daemon.stats.overruns == 0


def test_non_finite_solver_result_holds_the_last_goals_and_faults(running):
    robot, mock, daemon, rig = running
    real_step = daemon.motion.step

    def broken():
        tick = real_step()
        tick.solution.a[:] = np.nan
        return tick

    rig.run_for(0.2)
    daemon.motion.step = broken
    rig.wait_state("faulted", within=0.1)
    assert "non-finite" in daemon.reason
    held = _goal_ticks(mock)
    rig.run_for(0.3)
    assert _goal_ticks(mock) == held  # the last valid goals, unchanged
    for j in robot.joints:
        lo, hi = sorted(j.servo.rad_to_ticks(x, j.direction, j.offset) for x in
                        (j.lower, j.upper))
        assert lo <= held[j.id] <= hi


def test_solver_exception_faults_instead_of_killing_the_loop(running):
    _, _, daemon, rig = running

    def boom():
        raise np.linalg.LinAlgError("SVD did not converge")

    daemon.motion.step = boom
    rig.wait_state("faulted", within=0.1)
    assert "LinAlgError" in daemon.reason
    rig.run_for(0.2)
    assert rig.thread.is_alive() and daemon.state == "faulted"


def test_pause_hold_resume_and_live_target(running):
    """Pause stops the choreography's clock while the solver keeps the body balanced and brings
    it to rest (goals still streamed, velocities decaying to zero, contacts held); hold freezes
    the goals themselves; resume continues the choreography from where it stopped."""
    robot, mock, daemon, rig = running
    rig.run_for(0.3)  # in the middle of the reach: the arm is moving
    moving = np.abs(daemon.motion.v).max()
    assert moving > 0.2
    assert rig.ask("pause")["state"] == "paused"
    t = daemon.motion.t
    ticks = daemon.stats.ticks
    rig.run_for(0.8)
    assert daemon.stats.ticks > ticks + 150  # the loop ran on …
    assert daemon.motion.t == t  # … and the choreography clock stopped
    assert np.abs(daemon.motion.v).max() < 0.1 * moving, "the solver brought the body to rest"
    sol = daemon.solution
    assert sol.valid and max(sol.track_errors[c.name] for c in robot.contacts) < 1e-3
    refused = rig.ask("target", track="right_hand", value=[0.02, 0, 0.0])
    assert refused["ok"] is False and "paused" in refused["error"]
    assert rig.ask("resume")["state"] == "running"
    rig.run_for(0.2)
    assert daemon.motion.t > t + 0.1
    reply = rig.ask("target", track="right_hand", value=[0.02, 0, 0.0], duration=0.3)
    assert reply["ok"], reply
    rig.run_for(1.2)
    assert daemon.status()["tracks"]["right_hand"] < 0.005
    assert rig.ask("hold")["state"] == "holding"
    held = _goal_ticks(mock)
    rig.run_for(0.3)
    assert _goal_ticks(mock) == held  # hold: the goals themselves are frozen
    bad = rig.ask("target", track="right_hand", value=[float("nan"), 0, 0])
    assert bad["ok"] is False
    assert rig.ask("resume")["state"] == "running"
