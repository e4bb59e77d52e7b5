"""The loop in-process (mock bus through MockPort), on its virtual clock: guards that a separate
process cannot easily provoke. Every wait is on the daemon's own time ("after 0.8 s of daemon
time"), never a wall-clock sleep: the machine being busy changes nothing but how long it takes."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import robotd.motion.motion as motion_module
from robotd.bus.mock import MockBus
from robotd.choreography import Choreography, load_choreography
from robotd.model import load_robot
from robotd.model.robot import Robot
from tests.conftest import CONFIGS
from tests.support.virtual_rig import HANG_GUARD, VirtualRig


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


@pytest.mark.slow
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

    def broken(dt=None):
        tick = real_step(dt)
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

    def boom(dt=None):
        raise np.linalg.LinAlgError("SVD did not converge")

    daemon.motion.step = boom
    rig.wait_state("faulted", within=0.1)
    assert "LinAlgError" in daemon.reason
    rig.run_for(0.2)
    assert rig.thread.is_alive() and daemon.state == "faulted"


def test_a_plan_held_too_long_faults_and_resume_moves_it_again(running, monkeypatch):
    """A plan whose ticks all hold (no try keeps the strict constraints: forced here by a solver
    that reports every tick held) keeps its pose and its goals; after `control.fault.max_hold`
    (1 s) of daemon time on end the robot is faulted, the reason naming the hold, the last goals
    still held. `resume` recovers the motion where the body is, and with the solver itself
    again it moves."""
    robot, mock, daemon, rig = running
    assert robot.config.control.fault.max_hold == 1.0
    real = motion_module.solve

    def holding(*args, **kwargs):
        sol = real(*args, **kwargs)
        return dataclasses.replace(sol, a=np.zeros_like(sol.a), held=True, valid=False,
                                   hold_reason="no try kept the contacts (a forced hold)")

    rig.run_for(0.2)
    monkeypatch.setattr(motion_module, "solve", holding)
    rig.run_for(0.1)
    goals, t = _goal_ticks(mock), daemon.motion.t
    rig.run_for(0.6)
    held = daemon.faults.held_for
    assert daemon.state == "running" and 0.65 <= held < 0.75, held
    assert _goal_ticks(mock) == goals and not daemon.motion.v.any()
    assert daemon.motion.t > t + 0.55  # the choreography's clock goes on
    rig.wait_state("faulted", within=0.4)
    assert "the plan has held its pose for 1.00 s (control.fault.max_hold 1 s): no try kept " \
           "the contacts (a forced hold)" in daemon.reason, daemon.reason
    rig.run_for(0.2)
    assert daemon.state == "faulted" and _goal_ticks(mock) == goals
    monkeypatch.undo()
    assert rig.ask("resume")["ok"]
    rig.wait_state("running", within=10.0)
    t = daemon.motion.t
    rig.run_for(0.5)
    assert daemon.state == "running" and daemon.faults.held_for == 0.0
    assert daemon.motion.t > t + 0.45
    assert not daemon.solution.held and daemon.solution.valid


@pytest.mark.slow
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


def _overrunning(rig: VirtualRig, every: int, periods: float) -> Callable:
    """A tick observer (added to the daemon) that takes `periods` periods of daemon time every
    `every`-th tick: the loop overruns then, as on a busy machine."""
    count = [0]

    def slow(*_) -> None:
        count[0] += 1
        if count[0] % every == 0:
            rig.clock.t += periods * rig.daemon.period

    rig.daemon.tick_observers.append(slow)
    return slow


@pytest.mark.slow
def test_overruns_never_slow_the_choreography(running):
    """Ticks that overrun (here: a tick observer that takes 2.4 periods of daemon time every
    tenth tick) are skipped, and the tick after them steps the motion by their time too: the
    choreography's clock keeps the daemon's, within one period. A stall beyond
    `LIMITS.catch_up_seconds` loses only its excess, counted in the stats."""
    from robotd.core.bounds import LIMITS

    _, _, daemon, rig = running
    slow = _overrunning(rig, every=10, periods=2.4)
    t0, m0, over0 = rig.clock.now(), daemon.motion.t, daemon.stats.overruns
    rig.run_for(2.0)
    elapsed, advanced = rig.clock.now() - t0, daemon.motion.t - m0
    assert daemon.stats.overruns - over0 >= 40  # ~32 stalls of 2–3 skipped ticks each
    assert abs(advanced - elapsed) <= daemon.period + 1e-9, (advanced, elapsed)
    assert daemon.stats.lost_seconds == 0.0
    assert daemon.state == "running", daemon.reason
    daemon.tick_observers.remove(slow)
    stall = 1.6 * LIMITS.catch_up_seconds  # within the servos' reply window (else a fault)
    stalled = [False]

    def once(*_):
        if not stalled[0]:
            stalled[0] = True
            rig.clock.t += stall

    daemon.tick_observers.append(once)
    t0, m0 = rig.clock.now(), daemon.motion.t
    rig.run_for(0.5)
    elapsed, advanced = rig.clock.now() - t0, daemon.motion.t - m0
    lost = daemon.stats.lost_seconds
    assert lost == pytest.approx(stall + daemon.period - LIMITS.catch_up_seconds,
                                 abs=daemon.period)
    assert daemon.state == "running", daemon.reason
    assert abs(advanced - (elapsed - lost)) <= daemon.period + 1e-9, (advanced, elapsed, lost)


@pytest.mark.slow
def test_the_choreography_end_is_logged_with_its_clock_time(running, caplog):
    """When the choreography reaches its end the daemon logs its length in choreography time
    and in clock time (what a user compares: "8 s of motion took 8 s"), with overruns in
    between: the two agree to a tick."""
    import re

    _, _, daemon, rig = running
    _overrunning(rig, every=7, periods=1.5)
    caplog.set_level("INFO", logger="robotd.daemon")
    end = daemon.motion.choreography.duration
    while daemon.motion.t < end:
        rig.run_for(0.25)
    line = next(r.getMessage() for r in caplog.records if "s of choreography in" in r.getMessage())
    motion_s, clock_s, ticks = re.search(r"([\d.]+) s of choreography in ([\d.]+) s of clock "
                                         r"time, (\d+) ticks", line).groups()
    assert float(motion_s) == pytest.approx(end, abs=daemon.period)
    assert float(clock_s) == pytest.approx(float(motion_s), abs=daemon.period + 1e-3)
    assert int(ticks) < round(end / daemon.period)  # overruns skipped ticks; the time did not


def test_teach_frees_a_limb_its_goals_follow_and_it_comes_back_without_a_jump(running):
    """`teach r_sho_pitch`: torque off on the right arm (the shoulder and every joint it
    carries), the others keep theirs; a person moves the elbow (here: the mock's shaft) and its
    goal follows the present angle; `teach --end` turns the torque back on where the arm was
    left, paused there: the goal stays at the taught angle, the motion continues from it. A leg
    the robot stands on, an unknown joint and teaching twice are refused in one line."""
    robot, mock, daemon, rig = running
    by_name = {j.name: j for j in robot.joints}
    refused = rig.ask("teach", joints=["l_knee"])
    assert not refused["ok"] and "carries the active contact" in refused["error"]
    refused = rig.ask("teach", joints=["r_elbow"])
    assert not refused["ok"] and "did you mean 'r_el'" in refused["error"]
    reply = rig.ask("teach", joints=["r_sho_pitch"])
    assert reply["ok"] and set(reply["joints"]) == {"r_sho_pitch", "r_sho_roll", "r_el"}
    assert daemon.state == "teaching"
    arm = {by_name[n].id for n in reply["joints"]}
    rig.run_for(0.05)
    assert all(not mock.servos[i].torque for i in arm)
    assert all(mock.servos[j.id].torque for j in robot.joints if j.id not in arm)
    assert not rig.ask("teach", joints=["l_el"])["ok"]  # already teaching
    el = by_name["r_el"]
    taught = 1.2  # rad, inside r_el's range [-0.6, 1.6]
    mock.servos[el.id].position = float(el.servo.rad_to_ticks(taught, el.direction, el.offset))
    mock.servos[el.id].sync_present()  # a hand turned the shaft: the encoder reads it
    rig.run_for(0.2)
    goal = mock.servos[el.id].get("goal_position")
    assert abs(goal - mock.servos[el.id].position) <= 2  # the goal follows the present angle
    end = rig.ask("teach", end=True)
    assert end["ok"] and end["state"] == "paused" and daemon.state == "paused"
    rig.run_for(0.3)
    assert all(mock.servos[i].torque for i in arm)
    k = [j.name for j in daemon.joints].index("r_el")
    assert abs(daemon.motion.q[daemon.idx_q[k]] - taught) < 0.02  # the motion took the pose
    assert abs(el.servo.ticks_to_rad(mock.servos[el.id].get("goal_position"), el.direction,
                                     el.offset) - taught) < 0.05  # and the goal never jumped back
    assert not rig.ask("teach", end=True)["ok"]  # not teaching any more


def test_a_bounded_run_faulted_ends_at_its_duration_with_status_5(running):
    """`robotd run --duration S` that faults (here: torque off by command) does not wait for a
    `resume` for ever (issue 14 saw one sit 11 min): once S seconds have passed since the motion
    began it stops, torque as configured, and exits with EXIT_FAULTED."""
    from robotd.daemon.loop import EXIT_FAULTED

    _, mock, daemon, rig = running
    daemon.duration = rig.clock.now() - daemon.started_at + 0.3
    assert rig.ask("torque", on=False)["ok"] and daemon.state == "faulted"
    rig.run_for(0.2)
    assert daemon.state == "faulted"  # not yet
    with pytest.raises(RuntimeError, match="the loop ended"):
        rig.run_for(0.3)  # it stops (from a fault: no ramp) and the loop ends
    assert daemon.state == "stopped" and daemon.stop.ended_faulted
    assert rig.stop() == EXIT_FAULTED
    assert all(not s.torque for s in mock.servos.values())


def test_a_bounded_run_that_faults_before_its_motion_starts_ends_too():
    """A fault in the start-up ramp (a servo silent from torque-on): the motion never started,
    so `--duration` counts from the loop's first tick (issue 14: a Poppy bring-up sat until
    the benchmark's timeout)."""
    from robotd.bus.mock.bus import Window
    from robotd.daemon.loop import EXIT_FAULTED

    robot = load_robot(CONFIGS / "op3.yaml")
    robot.config.control.start.ramp_velocity = 0.2  # a long ramp

    def silent(mock: MockBus) -> None:
        mock.faults.silent[1] = [Window(0.3, 0.3, after_torque=True)]  # back for the stop

    rig = VirtualRig(robot, load_choreography(CONFIGS / "choreography" / "op3_reach.yaml",
                                              robot), place=silent)
    rig.daemon.duration = 1.0
    rig.wait_state("faulted", within=5.0)
    assert rig.daemon.started_at is None  # still in the ramp
    with pytest.raises(RuntimeError, match="the loop ended"):
        rig.run_for(2.0)
    assert rig.daemon.stop.ended_faulted and rig.stop() == EXIT_FAULTED


class GatedLoader:
    """The daemon's loader in this process (no child), held at a gate: a test decides when a
    load is ready, in daemon time."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.gate = threading.Event()
        self.gate.set()
        self.finished = threading.Event()

    def load(self, path, name: str) -> Choreography:
        self.gate.wait(HANG_GUARD)
        try:
            return load_choreography(path, self.robot)
        finally:
            self.finished.set()


@pytest.fixture
def timed(running):
    """The running rig with loads from configs/choreography through a GatedLoader; the deadline
    of every motion tick and the choreography it ran, in order."""
    robot, mock, daemon, rig = running
    daemon.loader = GatedLoader(robot)
    daemon.choreography_dir = CONFIGS / "choreography"
    ticks: list[tuple[float, str]] = []
    daemon.tick_observers.append(lambda *_: ticks.append((daemon.deadline,
                                                          daemon.choreography.name)))
    return daemon, rig, ticks


def _load_reply(daemon, rig, **args) -> dict:
    """A load through the loop's queue: its reply once the loader (gate open) has built it."""
    loader = daemon.loader
    loader.finished.clear()
    replies: list[dict] = []
    daemon.post("load", args, replies.append)
    rig.run_for(daemon.period)  # the loop takes the command
    assert loader.finished.wait(HANG_GUARD)
    for _ in range(20):
        if replies:
            return replies[0]
        rig.run_for(1.5 * daemon.period)
    raise AssertionError("no reply to load")


def test_a_timed_load_begins_on_the_tick_at_its_time(timed):
    """`load FILE at=T` (a fleet's start) arms the ready motion; the loop shifts its ticks' phase
    once so that a deadline falls on T itself, and that tick writes the new choreography's first
    goals (the mock's trace: a Sync Write at T). Before it, the old choreography runs on."""
    daemon, rig, ticks = timed
    old = daemon.choreography.name
    at = rig.clock.now() + 0.4 + 0.37 * daemon.period  # off the ticks' phase
    reply = _load_reply(daemon, rig, file="op3_reach_left.yaml", at=at)
    assert reply["ok"] and reply["at"] == at and 0 < reply["starts_in"] < 0.4, reply
    rig.run_for(0.1)  # a status snapshot or two later
    st = daemon.status()
    assert st["timed"] == "load op3_reach_left.yaml" and st["timed_at"] == at, st
    rig.run_for(at - rig.clock.now() + 3 * daemon.period)
    first = next(k for k, (_, name) in enumerate(ticks) if name != old)
    assert ticks[first][0] == pytest.approx(at, abs=1e-9)
    assert ticks[first][1] == "op3_reach_left"
    # the phase was shifted once, when the load was armed: about `at`, a period apart
    assert all(b - a == pytest.approx(daemon.period, abs=1e-9)
               for (a, _), (b, _) in zip(ticks[first - 5:], ticks[first - 4:], strict=False))
    writes = [e["t"] for e in rig.events() if e.get("inst") == "sync_write"]
    assert any(abs(t - at) < 2e-6 for t in writes), "no goal write at the start time"
    st = daemon.status()
    assert st["began_at"] == pytest.approx(at, abs=1e-9) and st["timed"] is None
    # the motion began at the start time: its clock is the daemon's since, plus the tick's step
    assert daemon.motion.t == pytest.approx(ticks[-1][0] - at + daemon.period, abs=1e-9)


def test_timed_commands_are_refused_late_cancelled_or_applied_at_their_time(timed):
    daemon, rig, ticks = timed
    old = daemon.choreography.name
    now = rig.clock.now()
    # `at` not ahead by more than a tick, or too far ahead: refused at once
    for at, why in ((now, "not ahead of the daemon's clock"),
                    (now + 1e4, "limits.timed_ahead_seconds")):
        reply = rig.ask("pause", at=at)
        assert not reply["ok"] and why in reply["error"], reply
    # ready only after its time: refused, nothing changes
    daemon.loader.gate.clear()
    daemon.loader.finished.clear()
    replies: list[dict] = []
    daemon.post("load", {"file": "op3_reach_left.yaml", "at": now + 0.05}, replies.append)
    rig.run_for(0.1)
    daemon.loader.gate.set()
    assert daemon.loader.finished.wait(HANG_GUARD)
    while not replies:
        rig.run_for(1.5 * daemon.period)
    assert not replies[0]["ok"] and "ms after its start time" in replies[0]["error"], replies
    assert daemon.choreography.name == old
    # armed, then called off by a pause (what a fleet sends when another robot refused)
    at = rig.clock.now() + 0.3
    assert _load_reply(daemon, rig, file="op3_reach_left.yaml", at=at)["ok"]
    again = rig.ask("resume", at=at + 1)
    assert not again["ok"] and "one at a time" in again["error"], again
    reply = rig.ask("pause")
    assert reply["ok"] and reply["cancelled"] == "load op3_reach_left.yaml", reply
    assert daemon.state == "paused"
    rig.run_for(at - rig.clock.now() + 0.05)
    assert daemon.choreography.name == old and daemon.status()["timed"] is None
    # a timed resume and pause: applied on the tick at their time
    for name, before, after in (("resume", "paused", "running"), ("pause", "running", "paused")):
        at = rig.clock.now() + 0.2 + 0.61 * daemon.period
        reply = rig.ask(name, at=at)
        assert reply["ok"] and reply["state"] == before, reply
        rig.clock.run_until(at - daemon.period / 4, timeout=HANG_GUARD)
        assert daemon.state == before
        rig.clock.run_until(at + daemon.period / 4, timeout=HANG_GUARD)
        assert daemon.state == after and rig.clock.now() == pytest.approx(at, abs=1e-9)
    # a fault cancels a timed load: the robot never starts it by itself after a resume
    at = rig.clock.now() + 0.3
    assert _load_reply(daemon, rig, file="op3_reach_left.yaml", at=at)["ok"]
    assert rig.ask("torque", on=False)["ok"]
    assert daemon.state == "faulted" and daemon.status()["timed"] is None
    rig.run_for(at - rig.clock.now() + 0.05)
    assert daemon.choreography.name == old


@given(st.floats(0.0, 1e5), st.floats(0.0, 600.0), st.floats(1e-4, 0.05))
def test_the_phase_shift_puts_a_deadline_on_at_within_half_a_period(next_deadline, ahead, period):
    from robotd.daemon.timed import aligned_deadline

    at = next_deadline + ahead
    moved = aligned_deadline(next_deadline, at, period)
    assert abs(moved - next_deadline) <= period / 2 + 1e-9 * max(1.0, at)
    n = (at - moved) / period
    assert n >= -1e-9 and abs(n - round(n)) < 1e-6
    assert aligned_deadline(at + period, at, period) == at + period  # already past: kept


def test_a_stall_of_the_machine_is_not_a_silent_servo(running):
    """The loop itself held up longer than fault.reply_window (the machine stalled inside a
    tick): the answers collected after it are fresh, so no servo counts as silent and the run
    goes on (the stall is counted as overruns); a servo that does not answer still faults once
    the window has passed."""
    from robotd.bus.mock.bus import Window

    robot, mock, daemon, rig = running
    window = robot.config.control.fault.reply_window
    step = daemon._step

    def stalled(now: float, dt: float) -> None:
        daemon._step = step
        rig.clock.t += 2.5 * window  # the tick's own work took that long
        step(now, dt)

    daemon._step = stalled
    rig.run_for(0.2)
    assert daemon._step is step and daemon.stats.overruns >= 2  # the stall did happen
    assert daemon.state == "running", daemon.reason
    now = rig.clock.now()
    mock.faults.silent[1] = [Window(now)]
    rig.run_for(window + 4 * daemon.period)
    assert daemon.state == "faulted" and "no reply from servo 1 " in daemon.reason


def _stall_after_the_read(rig: VirtualRig, seconds: float) -> None:
    """Once: the loop's thread is not scheduled for `seconds` after a tick sent its read (the
    machine is busy between two ticks): the clock jumps at the end of the tick's last step."""
    daemon = rig.daemon
    publishing = daemon.publishing
    publish = publishing.publish

    def stalled(now: float) -> None:
        publishing.publish = publish
        publish(now)
        rig.clock.t += seconds

    publishing.publish = stalled


@pytest.mark.parametrize("windows", [1.5, 10.0])
def test_a_stall_between_ticks_is_a_stall_not_a_silent_servo(running, windows, caplog):
    """The machine holds the loop up between two ticks for `windows` reply windows: no read goes
    out meanwhile, so no servo missed one; the run goes on, the stall is logged once as a stall
    and counted (count, longest, choreography time lost), and the choreography kept the clock's
    pace up to the catch-up step."""
    from robotd.core.bounds import LIMITS

    robot, _, daemon, rig = running
    window = robot.config.control.fault.reply_window
    caplog.set_level("INFO", logger="robotd.daemon")
    rig.run_for(0.1)
    stalls0, lost0, m0, t0 = (daemon.stats.stalls, daemon.stats.lost_seconds, daemon.motion.t,
                              rig.clock.now())
    _stall_after_the_read(rig, windows * window)
    rig.run_for(0.3)
    rig.run_for(0.3)  # the ticks after it (the clock may have jumped past the first limit)
    assert daemon.state == "running", daemon.reason
    assert daemon.stats.stalls == stalls0 + 1
    assert daemon.stats.stall_longest >= windows * window - daemon.period - 1e-9
    lost = daemon.stats.lost_seconds - lost0
    assert lost == pytest.approx(windows * window + daemon.period - LIMITS.catch_up_seconds,
                                 abs=daemon.period)
    advanced, elapsed = daemon.motion.t - m0, rig.clock.now() - t0
    assert abs(advanced - (elapsed - lost)) <= daemon.period + 1e-9
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("stall:")]
    assert len(lines) == 1 and "no reply" not in caplog.text, caplog.text
    assert "outside its work (the loop's thread was not running)" in lines[0]
    status = daemon.status()
    assert status["stalls"] == daemon.stats.stalls
    assert status["stall_longest_ms"] == pytest.approx(1e3 * daemon.stats.stall_longest, abs=0.1)
    assert status["lost_ms"] == pytest.approx(1e3 * daemon.stats.lost_seconds, abs=0.1)


def test_a_silent_servo_faults_within_the_window_even_across_a_stall(running):
    """Servo 1 goes silent; two ticks later the machine holds the loop up for three reply
    windows. The fault still comes, naming servo 1 alone, within the window of ticks the loop
    made (the stall's time is not the servo's), and not at the stall."""
    from robotd.bus.mock.bus import Window

    robot, mock, daemon, rig = running
    window = robot.config.control.fault.reply_window
    rig.run_for(0.1)
    mock.faults.silent[1] = [Window(rig.clock.now())]
    ticks0 = daemon.stats.ticks
    rig.run_for(2 * daemon.period)
    _stall_after_the_read(rig, 3 * window)
    rig.run_for(2 * daemon.period)
    assert daemon.state == "running", daemon.reason  # the stall itself is not the fault
    rig.wait_state("faulted", within=window + 5 * daemon.period)
    made = (daemon.stats.ticks - ticks0) * daemon.period
    assert window < made <= window + 3 * daemon.period, made
    name = next(j.name for j in robot.joints if j.id == 1)
    assert daemon.reason.startswith(f"no reply from servo 1 ({name}) for more than 100 ms")


def test_readings_never_blank_last_value_and_age_then_stale(running):
    """While servo 1 is silent its reading stays the last good one (status, stream snapshot,
    what joint_states is made of), with its age growing; once the fault stops the reads, every
    reading is flagged stale, none is blank."""
    from robotd.bus.mock.bus import Window

    robot, mock, daemon, rig = running
    window = robot.config.control.fault.reply_window
    rig.run_for(0.1)
    mock.faults.silent[1] = [Window(rig.clock.now())]
    silent_at = rig.clock.now()
    rig.run_for(0.8 * window)  # a snapshot (every 50 ms) published while it is silent
    status = daemon.status()
    one = next(s for s in status["servos"] if s["id"] == 1)
    assert one["present"] is not None and not one["stale"]
    published = daemon._snapshot["now"]
    assert published > silent_at + daemon.period
    assert one["missing_ms"] == pytest.approx(1e3 * (published - silent_at), abs=1e3 * 2 *
                                              daemon.period)
    assert all(s["present"] is not None for s in status["servos"])
    k = daemon.servo_keys.index(1)
    assert daemon.present.missing == [1] and np.isnan(daemon.present.positions[k])
    snap = daemon._snapshot["present"]
    assert np.isfinite(snap.positions).all() and set(snap.servos) == set(daemon.servo_keys)
    assert snap.servos[1].position == pytest.approx(one["present"], abs=1e-5)
    rig.wait_state("faulted", within=window)
    rig.run_for(1.5 * window)
    status = daemon.status()
    assert all(s["stale"] and s["present"] is not None for s in status["servos"])


def test_a_stall_during_the_start_up_ramp_does_not_time_it_out():
    """The ramp's deadline is on loop time: the machine holding the loop up for longer than
    the whole ramp timeout while it ramps is a stall, and the start-up goes on to running."""
    robot = load_robot(CONFIGS / "op3.yaml")
    robot.config.control.start.ramp_velocity = 4.0
    robot.config.control.start.ramp_timeout = 0.5
    rig = VirtualRig(robot, load_choreography(CONFIGS / "choreography" / "op3_reach.yaml",
                                              robot))
    try:
        rig.wait_state("ramping", within=5.0)
        _stall_after_the_read(rig, 1.0)
        rig.wait_state("running", within=5.0)
        assert rig.daemon.stats.stalls >= 1 and not rig.daemon.reason
    finally:
        rig.stop()
