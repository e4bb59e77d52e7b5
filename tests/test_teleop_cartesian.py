"""Tool following (`robotd run --leader` with a dissimilar follower): the leader arm's tool
displacement, by forward kinematics on its own model, moves a Cartesian track of the follower
through its solver. The mapping (axes, scale, pacing, the track), the part in one process on a
scripted leader, and end to end: an OP3 on a pty mock whose right hand follows the
OpenManipulator-X's tool on another, balanced and valid on every tick."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from robotd.choreography import Choreography, load_choreography
from robotd.core.errors import ConfigError, UserError
from robotd.model import load_robot
from robotd.motion.teleop import Pacer, ToolKinematics, ToolMapping, axes_matrix, follow_track
from robotd.recording.npz import load_arrays
from tests.conftest import run_robotd
from tests.support.arm_mock import omx_config
from tests.support.paths import CONFIGS
from tests.support.teleop import (
    LeaderTool,
    ToolRig,
    answers,
    op3_follower,
    run_teleop,
)


@pytest.fixture
def pair(tmp_path):
    """(the OP3 follower's config with its leader section, the arm leader's config)."""
    (tmp_path / "f").mkdir()
    (tmp_path / "l").mkdir()
    return op3_follower(tmp_path / "f"), omx_config(tmp_path / "l")


# --- the mapping ------------------------------------------------------------------------------
def test_axes_map_the_leaders_axes_onto_the_followers():
    assert np.array_equal(axes_matrix(["x", "y", "z"]), np.eye(3))
    m = ToolMapping.from_axes(["-y", "x", "z"], 0.5)
    # the follower's x moves against the leader's y, its y with the leader's x, at half size
    assert np.allclose(m(np.array([0.1, 0.2, 0.3])), [-0.1, 0.05, 0.15])
    assert abs(np.linalg.det(m.matrix)) == 1.0


def test_the_pacer_moves_at_most_its_speed():
    p = Pacer(np.zeros(3), max_speed=0.5)
    steps = [p.step(np.array([0.1, 0.0, 0.0]), 0.005) for _ in range(50)]
    assert np.allclose(np.diff([s[0] for s in steps])[:38], 0.0025)  # 0.5 m/s at 200 Hz
    assert np.allclose(steps[-1], [0.1, 0.0, 0.0])  # there, and stays
    assert np.allclose(p.step(np.array([0.1, 0.001, 0.0]), 0.005), [0.1, 0.001, 0.0])


def test_the_tool_is_the_leaders_forward_kinematics(tmp_path):
    """robotd's tool position against Pinocchio on the URDF read directly, at random poses."""
    leader = omx_config(tmp_path)
    robot = load_robot(leader)
    servo = [j for j in robot.joints if j.servo is not None]
    kin = ToolKinematics(robot, "tool", [j.name for j in servo])
    ref = LeaderTool(leader)
    rng = np.random.default_rng(1)
    for _ in range(20):
        ticks = {j.id: int(t) for j, t in zip(servo, rng.integers(1600, 2500, len(servo)),
                                                strict=True)}
        angles = ref.ticks.angles(np.array([ticks[j.id] for j in servo], dtype=float))
        assert np.allclose(kin.position(angles), ref.position(ticks), atol=1e-9)
    with pytest.raises(UserError, match="no frame 'hand' for the leader's tool"):
        ToolKinematics(robot, "hand", [j.name for j in servo])


def test_the_track_a_tool_moves(tmp_path):
    op3 = load_robot(CONFIGS / "op3.yaml")
    stand = Choreography("stand", 5.0, [])
    added = follow_track(op3, stand, "r_hand", "--leader-track")
    assert [t.name for t in added.tracks] == ["r_hand"] and stand.tracks == []
    assert added.tracks[0].relative and added.tracks[0].kind == "position"
    reach = load_choreography(CONFIGS / "choreography" / "op3_reach_right.yaml", op3, echo=False)
    assert follow_track(op3, reach, "right_hand", "x") is reach  # its own position track
    with pytest.raises(UserError, match="track 'head_level' of op3_reach_right is an "
                                        "orientation track"):
        follow_track(op3, reach, "head_level", "x")
    with pytest.raises(UserError, match=r"^--leader-track: no track or frame 'r_hnd' "):
        follow_track(op3, stand, "r_hnd", "--leader-track")


@pytest.mark.parametrize("section, message", [
    ("leader: {axes: [x, x, z]}\n", "leader.axes: each of the leader's axes once"),
    ("leader: {axes: [x, y]}\n", "leader.axes"),
    ("leader: {scale: 0}\n", "leader.scale: out of range"),
    ("leader: {follow: hand}\n", "leader.follow"),
    ("leader: {max_speed: -1}\n", "leader.max_speed: out of range"),
])
def test_leader_config_errors_are_one_line(tmp_path, section, message):
    path = op3_follower(tmp_path, section)
    with pytest.raises(ConfigError) as err:
        load_robot(path)
    lines = err.value.lines
    assert len(lines) == 1 and message in lines[0] and str(path) in lines[0], lines


# --- the part, in one process ---------------------------------------------------------------
def test_the_hand_follows_the_tool_balanced_and_paced(pair):
    follower, leader = pair
    rig = ToolRig(follower, leader)
    start_hand = rig.hand()
    ticks = [rig.tick() for _ in range(40)]
    origin = rig.part.origin
    # the leader's base turns and its shoulder leans back, 0.1 rad each: its tool moves some
    # 4 cm, to the right, back and up; the hand by half of that
    moved = rig.leader.positions.copy()
    moved[0] -= 0.1
    moved[1] -= 0.1
    rig.leader.positions = moved
    targets = []
    for _ in range(400):
        ticks.append(rig.tick())
        targets.append(rig.target()[:3])
    want = 0.5 * (rig.part.kin.position(moved) - origin)
    assert np.linalg.norm(want) > 0.01
    assert all(t.solution.valid for t in ticks)
    assert np.allclose(targets[-1], want, atol=1e-9)  # a relative track: the offset itself
    # paced: the target never moved faster than leader.max_speed (0.5 m/s)
    speed = np.linalg.norm(np.diff(np.array(targets), axis=0), axis=1) / rig.period
    assert speed.max() <= 0.5 + 1e-9 and speed[0] == pytest.approx(0.5)
    assert np.linalg.norm(rig.hand() - start_hand - want) < 2e-3
    # a silent leader: the target stays where it was, said once
    rig.leader.positions = None
    held = rig.target()
    for _ in range(150):
        assert rig.tick().solution.valid
    assert np.array_equal(rig.target(), held) and rig.part.holding


def test_a_loop_that_overruns_steps_the_follower_by_one_period(pair):
    """Every tick two periods late (a loaded machine): the kernel would step the motion by 10 ms
    a tick; while following, the part makes each step one period, and the OP3 keeps its soles
    and its validity through the arm's move (stepped by 10 ms it held its pose within 1 s)."""
    follower, leader = pair
    rig = ToolRig(follower, leader)
    late = 2 * rig.period
    start = rig.leader.positions.copy()
    valid = []
    for i in range(400):
        rig.leader.positions = start - np.eye(len(start))[0] * min(0.1, 0.01 * i)  # 1 rad/s
        dt = rig.part.before_step(late)
        assert dt == rig.period
        tick = rig.motion.step(dt)
        rig.t.t += late
        valid.append(tick.solution.valid and not tick.solution.held)
    assert all(valid)
    errors = tick.solution.track_errors
    assert max(errors["l_foot"], errors["r_foot"]) < 1e-5


def test_a_target_out_of_reach_is_a_tracking_error_not_a_fault(tmp_path):
    (tmp_path / "f").mkdir()
    (tmp_path / "l").mkdir()
    follower = op3_follower(tmp_path / "f", "leader: {track: r_hand, scale: 3}\n")
    rig = ToolRig(follower, omx_config(tmp_path / "l"))
    for _ in range(20):
        rig.tick()
    far = rig.leader.positions.copy()
    far[1] += 0.8  # the arm's shoulder far forward: 3 × its tool's travel is out of the hand's
    rig.leader.positions = far
    ticks = [rig.tick() for _ in range(500)]
    assert all(t.solution.valid for t in ticks)  # the hand's track gave way, never balance
    reference = rig.track.origin + rig.target()[:3]
    assert np.linalg.norm(rig.target()[:3]) > 0.3  # the target went out there …
    assert np.linalg.norm(reference - rig.hand()) > 0.1  # … the hand could not: an error left
    assert not rig.part.refused


# --- end to end --------------------------------------------------------------------------------
def _soles_drift(robot, q: np.ndarray) -> float:
    """The largest distance either sole frame moved from where it was at the first tick [m]."""
    model, data = robot.model, robot.model.createData()
    ids = [robot.frame_id(c.frame) for c in robot.contacts]
    places = []
    for row in q:
        pin.framesForwardKinematics(model, data, row)
        places.append([data.oMf[i].translation.copy() for i in ids])
    p = np.array(places)
    return float(np.linalg.norm(p - p[0], axis=2).max())


def test_an_op3_hand_follows_the_arms_tool(tmp_path, pair):
    follower, leader = pair
    # a person turns the leader's base by 0.1 rad, 8 s after its torque went off (the follower
    # runs by then, even after a slow start-up): its tool swings ~27 mm, mostly to the right
    s = run_teleop(tmp_path, follower, leader, 10.0, hand=("--hand", "11:2167:+8"),
                   run_args=("--record", "follow.npz"))
    assert s.code == 0, s.log
    assert "ERROR" not in s.log and "fault" not in s.log.lower(), s.log
    assert "the follower follows its tool with r_hand (scale 0.5, axes x, y, z)" in s.log
    tool = LeaderTool(leader)
    path = tool.path(s.leader)
    # following began before the person moved the arm: from the leader's first pose
    began = re.search(r"r_hand follows its tool from \((\S+), (\S+), (\S+)\) m", s.log)
    assert began, s.log
    assert np.allclose([float(x) for x in began.groups()], path[0][1], atol=1e-4)
    assert answers(s.leader, tool.present)[-1][1][11] == 2167  # where the person left it
    rec = load_arrays(tmp_path / "follow.npz")
    assert len(rec["valid"]) > 1000 and rec["valid"].all()  # every planned tick valid
    op3 = load_robot(follower)
    assert _soles_drift(op3, rec["q"]) < 5e-4  # both soles stay put
    k = list(rec["track_names"]).index("r_hand")
    hand = rec["track_position"][:, k]
    moved = hand[-1] - hand[0]
    want = 0.5 * (path[-1][1] - path[0][1])
    assert np.linalg.norm(want) > 0.01
    cos = moved @ want / (np.linalg.norm(moved) * np.linalg.norm(want))
    assert cos > 0.95, (moved, want)
    assert np.linalg.norm(moved) == pytest.approx(np.linalg.norm(want), rel=0.2), (moved, want)
    # the leader was never torqued
    assert not [e for e in s.leader if e.get("inst") == "write" and e.get("addr") == 64
                and e.get("value") == 1]


def test_a_silent_leader_holds_the_hand(tmp_path, pair):
    follower, leader = pair
    s = run_teleop(tmp_path, follower, leader, 3.0, kill_leader_after=0.8,
                   run_args=("--record", "silent.npz"))
    assert s.code == 0, s.log
    assert s.log.count("silent for more than 500 ms: the follower holds the target of r_hand "
                       "where it is") == 1, s.log
    assert "fault" not in s.log.lower(), s.log
    rec = load_arrays(tmp_path / "silent.npz")
    assert rec["valid"].all()
    assert _soles_drift(load_robot(follower), rec["q"]) < 5e-4


def test_tool_following_errors_are_one_line(tmp_path, pair):
    follower, leader = pair
    out = run_robotd("run", "--config", follower, "--leader-track", "r_hand")
    assert out.returncode == 2 and "--leader-track: only with --leader" in out.stderr
