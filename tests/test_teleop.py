"""Leader–follower teleoperation (`robotd run --leader`), end to end on two pty mocks: the
leader's servos (torque off) moved by the mock's hand player, the follower following joint to
joint; a leader that goes silent holds the follower without a fault."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import run_robotd
from tests.support.arm_mock import omx_config
from tests.support.teleop import Twin, answers, goal_writes, latencies, run_teleop

HOLD_AT_STOP = "  stop: {action: hold, torque: keep}\n"


@pytest.fixture
def arms(tmp_path):
    """Twin OpenManipulator-X configs: the follower holds its pose when its run ends."""
    (tmp_path / "f").mkdir()
    (tmp_path / "l").mkdir()
    return omx_config(tmp_path / "f", HOLD_AT_STOP), omx_config(tmp_path / "l")


def test_the_follower_follows_the_leader_to_within_a_milliradian(tmp_path, arms):
    follower, leader = arms
    # a person moves the leader's shoulder from the leader's torque-off on connection (before
    # the follower runs), then its elbow, base and gripper in turn once the follower's loop
    # reads it (@: however long the follower's start-up took), ~2 s of motion at 1 rad/s
    s = run_teleop(tmp_path, follower, leader, 4.5,
                   hand=("--hand", "12:1500:+0", "--hand", "13:2400:@0.5",
                         "--hand", "11:2700:@1.2", "--hand", "15:1900:@2.4"))
    assert s.code == 0, s.log
    assert "ERROR" not in s.log and "fault" not in s.log.lower(), s.log
    assert "the follower follows joint1, joint2, joint3, joint4, gripper_left_joint" in s.log
    twin = Twin(follower, leader)
    # the leader was never torqued: no torque-on written to it
    assert not [e for e in s.leader if e.get("inst") == "write" and e.get("addr") == 64
                and e.get("value") == 1]
    lead = twin.angles(answers(s.leader, twin.present)[-1][1])
    rest = twin.angles(answers(s.follower, twin.present)[-1][1], lead=False)
    assert np.abs(rest - lead).max() < 1e-3, (rest, lead)
    assert lead[1] == pytest.approx((1500 - 2048) / 651.9, abs=2e-3)  # the hand's pose
    lat = latencies(s, twin, 0.005)  # 200 Hz
    # in ticks made (not wall time): the goal of the tick that read the leader, or the next, for
    # a reading the follower's speed limits let it take in one tick; one that needs more (the
    # leader stepped further, e.g. its mock held up by a busy machine) within 2 of the pacing
    direct = [x.ticks for x in lat if x.paced <= 1]
    assert len(direct) > 20 and np.percentile(direct, 99) <= 2, (len(direct),
                                                                 sorted(direct)[-10:])
    assert all(x.ticks <= x.paced + 2 for x in lat if x.paced > 1), lat
    # goals never jump: once the follower's loop reads its leader, each tick moves a goal at
    # most a joint's speed limit × the period toward the leader (a tick the loop was held up
    # for is not made up: the follower lags instead), give or take a tick of rounding
    begun = answers(s.leader, twin.present)[0][0]
    sent = np.array([twin.angles(w, lead=False) for t, w in goal_writes(s.follower, twin.goal)
                     if t > begun])
    tick = np.abs(twin.angles({b.id: 2049 for _, b in twin.pairs}, lead=False)
                  - twin.angles({b.id: 2048 for _, b in twin.pairs}, lead=False))
    steps = np.abs(np.diff(sent, axis=0))
    assert len(sent) > 100 and (steps <= twin.speed * 0.005 + tick + 1e-12).all(), \
        steps.max(axis=0)


def test_a_silent_leader_holds_the_follower(tmp_path, arms):
    follower, leader = arms
    s = run_teleop(tmp_path, follower, leader, 2.5, hand=("--hand", "12:1300:+0"),
                   kill_leader_after=0.8)
    assert s.code == 0, s.log
    assert s.log.count("silent for more than 500 ms: the follower holds its pose") == 1, s.log
    assert "fault" not in s.log.lower(), s.log
    twin = Twin(follower, leader)
    writes = goal_writes(s.follower, twin.goal)
    after = [w for t, w in writes if t > s.leader_killed_at + 0.6]
    assert len(after) > 50
    assert all(w == after[0] for w in after)  # held
    assert after[0][12] == pytest.approx(1300, abs=1)  # where the leader last was


def test_leader_errors_are_one_line(tmp_path, arms):
    follower, leader = arms
    out = run_robotd("run", "--config", follower, "--leader-port", "/dev/null")
    assert out.returncode == 2 and "--leader-port: only with --leader" in out.stderr
    out = run_robotd("run", "--config", follower, "--port", "/nonexistent/a", "--leader",
                     leader, "--leader-port", "/nonexistent/b", "--socket",
                     tmp_path / "s.sock")
    assert out.returncode != 0 and len(out.stderr.strip().splitlines()) <= 2, out.stderr
    assert "/nonexistent/b" in out.stderr and "Traceback" not in out.stderr
