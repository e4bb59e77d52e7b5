"""`robotd retarget`: reading BVH (checked against bvhio's own reading and a hand-computed pose),
the skeleton maps, contact detection, ZMP preview control, and the command on short segments
of the CMU clips and on synthetic clips."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from robotd.choreography import load_choreography
from robotd.core.errors import UserError
from robotd.model import load_robot
from robotd.retarget.bvh import read_bvh
from robotd.retarget.clip_source import ClipSource
from robotd.retarget.contacts import detect
from robotd.retarget.person import make_person
from robotd.retarget.plan import Options, make_plan
from robotd.retarget.preview import plan_com
from robotd.retarget.robot_parts import find_parts
from robotd.retarget.skeleton_map import load_map, resolve
from robotd.studio.mocap import MocapOptions
from tests.conftest import CONFIGS, MOCAP, run_robotd
from tests.support.bvh_clips import hop, lift_left, lift_left_turning, stand, write_clip

OP3 = CONFIGS / "op3.yaml"
POPPY = CONFIGS / "poppy_humanoid.yaml"
WALK = MOCAP / "cmu_131_01.bvh"
HOP = MOCAP / "cmu_131_03.bvh"


def test_reader_matches_bvhio_world_positions():
    """World positions from bvhio's local poses chained here agree with bvhio's own hierarchy
    (its readAsHierarchy, independent of our forward kinematics)."""
    import bvhio

    clip = read_bvh(WALK)
    root = bvhio.readAsHierarchy(str(WALK))
    for frame in (0, 400, 900):
        root.loadPose(frame)
        for joint, _, _ in root.layout():
            p = joint.PositionWorld
            j = clip.index(joint.Name)
            assert np.allclose(clip.positions[frame, j], [p.x, p.y, p.z], atol=1e-3), joint.Name


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "YZX"])
def test_rotation_orders_agree_with_hand_computed_pose(tmp_path, order):
    """A knee bent 90° about x puts the ankle behind the knee, whatever the channel order."""
    def bend(t):
        return {"LeftKnee": (90.0, 0.0, 0.0)}

    clip = read_bvh(write_clip(tmp_path / "bend.bvh", bend, 0.1, order=order))
    knee, ankle = clip.positions[0, clip.index("LeftKnee")], \
        clip.positions[0, clip.index("LeftAnkle")]
    # (0, -6.9, 0) rotated +90° about x: (0, 0, -6.9)
    assert np.allclose(ankle - knee, [0.0, 0.0, -6.9], atol=1e-4)


def test_default_maps_find_the_cmu_legs():
    clip = read_bvh(WALK)
    m = resolve(clip.names, None, WALK)
    assert clip.names[m.joints["left_ankle"]] == "LeftAnkle"
    assert "cmu" in m.source


def test_map_file_renames_joints(tmp_path):
    names = {"LeftHip": "thigh_l", "LeftKnee": "calf_l", "LeftAnkle": "foot_l", "LeftToe": "ball_l"}
    clip = read_bvh(write_clip(tmp_path / "renamed.bvh", stand, 0.2, names=names))
    with pytest.raises(Exception, match="no legs"):
        resolve(clip.names, None, tmp_path / "renamed.bvh")
    mp = tmp_path / "map.yaml"
    mp.write_text(yaml.safe_dump({"skeleton": {"left_hip": "thigh_l", "left_knee": "calf_l",
                                                "left_ankle": "foot_l", "left_toe": "ball_l"}}))
    m = resolve(clip.names, load_map(mp), tmp_path / "renamed.bvh")
    assert clip.names[m.joints["left_knee"]] == "calf_l"
    assert clip.names[m.joints["right_knee"]] == "RightKnee"


def test_contacts_of_a_lifted_foot_and_of_a_hop(tmp_path):
    robot = load_robot(OP3)
    parts = find_parts(robot, {})
    clip = read_bvh(write_clip(tmp_path / "lift.bvh", lift_left, 2.5))
    person = make_person(clip, resolve(clip.names, None, clip.path), parts.leg)
    s = detect(person, parts.leg)
    left = s.robot["left"]
    up = person.t[~left]
    assert s.robot["right"].all()
    assert 1.0 < up.min() < 1.3 and 1.5 < up.max() < 1.8, (up.min(), up.max())
    assert not s.changes
    clip = read_bvh(write_clip(tmp_path / "hop.bvh", hop, 2.5))
    person = make_person(clip, resolve(clip.names, None, clip.path), parts.leg)
    s = detect(person, parts.leg)
    assert not s.person["left"].all() and not s.person["right"].all()
    assert s.robot["left"].all() and s.robot["right"].all()
    assert [c.what for c in s.changes] == ["flight"]


def test_preview_control_puts_the_zmp_on_the_reference_ahead_of_time():
    """A ZMP reference that steps 4 cm sideways at 2 s: the cart-table ZMP of the planned CoM
    follows it within 2 mm apart from the step itself, and the CoM starts moving before 2 s."""
    dt, zc = 0.01, 0.22
    t = np.arange(0, 4, dt)
    ref = np.zeros((len(t), 2))
    ref[t >= 2.0, 1] = 0.04
    com, zmp = plan_com(ref, dt, zc, np.zeros(2))
    away = np.abs(t - 2.0) > 0.3
    assert np.max(np.abs(zmp[away] - ref[away])) < 2e-3
    assert com[int(1.8 / dt), 1] > 2e-3  # moving 0.2 s ahead
    assert abs(com[-1, 1] - 0.04) < 1e-3
    # the cart-table ZMP computed independently from the CoM path's own second difference
    acc = np.gradient(np.gradient(com[:, 1], dt), dt)
    assert np.max(np.abs((com[:, 1] - zc / 9.81 * acc)[5:-5] - zmp[5:-5, 1])) < 2e-3


def _retarget(tmp_path, config, clip, *extra, name="out"):
    out = tmp_path / f"{name}.yaml"
    res = run_robotd("retarget", str(config), str(clip), "-o", str(out), *map(str, extra),
                     timeout=300)
    assert res.returncode == 0, res.stderr
    return out, json.loads(out.with_suffix(".report.json").read_text())


def test_walk_segment_keeps_its_steps_on_op3(tmp_path):
    """4–6 s of the walk: the person's steps are the robot's (lift-offs of both feet, landing
    where the scaled person's feet landed), the planned ZMP inside the soles, and the written
    file is an ordinary choreography."""
    out, rep = _retarget(tmp_path, OP3, WALK, "--start", "4.0", "--end", "6.0", "--no-solve")
    robot = load_robot(OP3)
    ch = load_choreography(out, robot)
    assert ch.events and {e.contact for e in ch.events} == {"l_foot", "r_foot"}
    lifts = [e for e in rep["contacts_robot"] if not e["down"]]
    assert len(lifts) >= 2
    assert rep["steps"]
    apart = [(c["t0"], c["t1"]) for c in rep["changes"] if c["what"] == "feet apart"]
    for s in rep["steps"]:  # where the person's feet, scaled, landed; or kept apart, reported
        assert s["error_mm"] <= 20.0 or any(a <= s["land"] <= b for a, b in apart), s
    assert rep["plan_zmp_margin_min_mm"] > 0


def test_lifted_foot_is_planned_valid_and_stands_in_physics(tmp_path):
    """A synthetic clip (stand, lift the left foot, put it back): every tick of the solver's
    run valid, and in MuJoCo the OP3 stays upright with its stance foot still."""
    clip = write_clip(tmp_path / "lift.bvh", lift_left, 2.5)
    out, rep = _retarget(tmp_path, OP3, clip)
    assert rep["valid_ticks"] == rep["ticks"]
    assert rep["zmp_margin_min_mm"] > 0
    npz = tmp_path / "sim.npz"
    res = run_robotd("simulate", str(OP3), str(out), "-o", str(npz), "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    assert not s["fell"] and s["upright_min"] > 0.95


def test_a_quick_twist_of_the_swing_foot_is_turned_at_the_bounded_rate(tmp_path):
    """The person's foot turns 0.6 rad (the yaw bound) in a 0.47 s swing: the robot's foot
    turns at most `turn_rate` rad per second of swing, keeps that turn after landing, and the
    change is reported; with no bound it turns as the person's did."""
    path = write_clip(tmp_path / "turn.bvh", lift_left_turning, 2.5)
    clip = read_bvh(path)
    m = resolve(clip.names, None, path)
    parts = find_parts(load_robot(OP3), {})
    turns = {}
    for rate in (Options().turn_rate, np.inf):
        plan = make_plan(clip, m, parts, Options(turn_rate=rate))
        foot = plan.feet["left"]
        up = np.flatnonzero(foot.xyz[:, 2] > 0.0)
        a, b = up[0], up[-1] + 1  # the swing: from the last sample down to the first down again
        turns[rate] = float(foot.yaw[b] - foot.yaw[a - 1])
        assert abs(turns[rate]) <= rate * float(plan.t[b] - plan.t[a - 1]) + 1e-9
        assert np.allclose(foot.yaw[b:], foot.yaw[b])  # held where it landed
        assert any(c.what == "swing turns" for c in plan.changes) == np.isfinite(rate)
    assert turns[np.inf] == pytest.approx(0.6, abs=1e-6)
    assert 0.3 < turns[Options().turn_rate] < turns[np.inf] - 0.05


def test_hop_segment_is_done_with_both_feet_down(tmp_path):
    out, rep = _retarget(tmp_path, OP3, HOP, "--start", "6.3", "--end", "7.5", "--no-solve")
    assert rep["both_feet_down_throughout"]
    assert any(c["what"] == "flight" for c in rep["changes"])
    assert load_choreography(out, load_robot(OP3)).events == []


def test_mirror_swaps_the_feet(tmp_path):
    # (kinematic: planned, the Poppy keeps both feet down, its soles too narrow for one foot)
    clip = write_clip(tmp_path / "lift.bvh", lift_left, 2.5)
    _, rep = _retarget(tmp_path, POPPY, clip, "--no-solve", "--kinematic", name="plain")
    _, mir = _retarget(tmp_path, POPPY, clip, "--mirror", "--no-solve", "--kinematic",
                       name="mirrored")
    assert {e["foot"] for e in rep["contacts_robot"]} == {"left"}
    assert {e["foot"] for e in mir["contacts_robot"]} == {"right"}
    assert [e["t"] for e in rep["contacts_robot"]] == [e["t"] for e in mir["contacts_robot"]]


def test_kinematic_baseline_uses_the_persons_com(tmp_path):
    _, plan = _retarget(tmp_path, OP3, WALK, "--start", "4.0", "--end", "5.0", "--no-solve",
                        name="planned")
    _, kin = _retarget(tmp_path, OP3, WALK, "--start", "4.0", "--end", "5.0", "--no-solve",
                       "--kinematic", name="kin")
    assert kin["kinematic"] and kin["plan_com_from_person_max_mm"] == 0.0
    assert plan["plan_com_from_person_max_mm"] > 0.0
    # the same steps; the plan slows the person's quick swings (the baseline keeps its timing)
    assert [(e["foot"], e["down"]) for e in kin["contacts_robot"]] == \
        [(e["foot"], e["down"]) for e in plan["contacts_robot"]]
    assert plan["duration_s"] >= kin["duration_s"]


def test_speed_stretches_time(tmp_path):
    clip = write_clip(tmp_path / "lift.bvh", lift_left, 2.5)
    _, rep = _retarget(tmp_path, OP3, clip, "--no-solve", "--speed", "0.5")
    stand = Options().lead_in + Options().lead_out  # still before and after the clip
    assert rep["duration_s"] == pytest.approx(5.0 + stand, abs=0.02)
    lift = [e["t"] for e in rep["contacts_robot"] if not e["down"]][0]
    lift_1x = [e["t"] for e in _retarget(tmp_path, OP3, clip, "--no-solve", name="once")[1][
        "contacts_robot"] if not e["down"]][0]
    lead = Options().lead_in
    assert lift - lead == pytest.approx(2 * (lift_1x - lead), abs=0.03)



# --- the studio's clip (`robotd studio --mocap`) ------------------------------------------------
def test_studio_skeleton_is_the_retargeters_person_at_clip_time(tmp_path, op3):
    """The skeleton the studio draws: every joint of the clip at the place the retargeter's own
    person has it (scaled, in the robot's ground frame), sampled at clip time t (between
    frames: linearly; clamped to the clip), its bones the clip's parent links."""
    path = write_clip(tmp_path / "lift.bvh", lift_left, 2.5, rate=50.0)
    src = ClipSource(op3, path, None, MocapOptions())
    clip, leg = src.clip, find_parts(op3, {}).leg
    sk = src.skeleton(MocapOptions())
    assert sk.points.shape == (clip.frames, len(clip.names), 3)
    assert sk.duration == pytest.approx(2.5)
    assert {tuple(b) for b in sk.bones.tolist()} == {
        (p, j) for j, p in enumerate(clip.parents) if p >= 0}
    assert len(sk.bones) == len(clip.names) - 1
    person = make_person(clip, src.map, leg)
    for role, joint in (("left_ankle", "LeftAnkle"), ("right_toe", "RightToe"),
                        ("head", "Head"), ("left_wrist", "LeftWrist")):
        j = clip.index(joint)
        for frame in (0, 50, 65, 90):
            assert np.allclose(sk.at(frame * clip.frame_time)[j], person[role][frame],
                               atol=1e-9), (role, frame)
    # in the robot's ground frame: standing on z = 0 with the feet about the origin, the hips
    # at the robot's leg length up; the lifted foot up mid-lift, the other still
    p0 = sk.at(0.0)
    feet = [clip.index(n) for n in ("LeftAnkle", "LeftToe", "RightAnkle", "RightToe")]
    assert np.allclose(p0[feet, :2].mean(axis=0), 0.0, atol=1e-9)
    assert abs(p0[feet, 2].min()) < 0.01
    assert 0.8 * leg < p0[clip.index("LeftHip"), 2] < 1.3 * leg
    ankle_l, ankle_r = clip.index("LeftAnkle"), clip.index("RightAnkle")
    assert sk.at(1.4)[ankle_l, 2] > p0[ankle_l, 2] + 0.02
    assert np.allclose(sk.at(1.4)[ankle_r], p0[ankle_r], atol=1e-6)
    # between frames, clamped, and as segments
    ft = clip.frame_time
    assert np.allclose(sk.at(65.25 * ft), 0.75 * sk.points[65] + 0.25 * sk.points[66])
    assert np.allclose(sk.at(-1.0), sk.points[0]) and np.allclose(sk.at(9.0), sk.points[-1])
    seg = sk.segments(1.3)
    assert seg.shape == (len(sk.bones), 2, 3)
    assert np.allclose(seg[:, 0], sk.at(1.3)[sk.bones[:, 0]])
    assert np.allclose(seg[:, 1], sk.at(1.3)[sk.bones[:, 1]])
    # placed from the segment's start, as the retargeter places it; mirrored: y → −y
    later = src.skeleton(MocapOptions(start=1.0))
    first = make_person(clip, src.map, leg, first=50)
    assert np.allclose(later.at(1.0)[ankle_l], first["left_ankle"][0], atol=1e-9)
    mirrored = src.skeleton(MocapOptions(mirror=True))
    assert np.allclose(mirrored.points[..., 1], -sk.points[..., 1])
    assert np.allclose(mirrored.points[..., [0, 2]], sk.points[..., [0, 2]])


def test_studio_retarget_maps_the_choreography_time_to_the_clip_time(tmp_path, op3):
    """The studio's retarget: the choreography `robotd retarget` writes (it loads), and for each
    of its times the clip time it shows: the segment's start through the lead-in, held through
    the pauses the plan adds for a weight shift, its end through the lead-out."""
    path = write_clip(tmp_path / "lift.bvh", lift_left, 2.5, rate=50.0)
    src = ClipSource(op3, path, None, MocapOptions())
    heard: list[str] = []
    res = src.retarget(MocapOptions(start=0.5, end=2.2, solve=False), heard.append)
    assert heard and "planning" in heard[0]
    out = tmp_path / "lift_retargeted.yaml"
    out.write_text(res.text)
    ch = load_choreography(out, op3)
    assert {"left_foot", "right_foot", "com"} <= {tr.name for tr in ch.tracks}
    lead_in, lead_out = Options().lead_in, Options().lead_out
    assert res.clip_time(0.0) == pytest.approx(0.5)
    assert res.clip_time(0.9 * lead_in) == pytest.approx(0.5)
    assert res.clip_time(res.duration) == pytest.approx(2.2, abs=0.02)
    assert res.clip_time(res.duration - 0.9 * lead_out) == pytest.approx(2.2, abs=0.02)
    steps = np.diff(res.clip_t)
    assert (steps >= -1e-12).all()  # the clip never runs backwards
    held = float((steps < 1e-9).sum() * (res.t[1] - res.t[0]))  # standing still as at the ends
    assert held >= lead_in + lead_out - 0.05
    assert res.clip_time(lead_in + 0.5) == pytest.approx(1.0, abs=0.03)  # (no pause before)
    assert any("lift-off" in line for line in res.summary)
    with pytest.raises(UserError, match="--start: after the clip's end"):
        src.retarget(MocapOptions(start=3.0), heard.append)
