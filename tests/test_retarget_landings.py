"""Where a step lands beside the standing foot (robotd.retarget.feet.foot_paths) and where the
ZMP is planned on one narrow sole (robotd.retarget.plan): against the robot's foot as it stands,
not the person's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linprog

from robotd.core.geometry import polygon_area
from robotd.model import load_robot
from robotd.retarget.bvh import read_bvh
from robotd.retarget.contacts import Schedule
from robotd.retarget.feet import foot_paths
from robotd.retarget.person import Person
from robotd.retarget.plan import Options, _inner, _turn_room, make_plan
from robotd.retarget.robot_parts import find_parts
from robotd.retarget.skeleton_map import resolve
from robotd.solver.consistency import polygon_edges, shrink, signed_margin
from tests.conftest import CONFIGS
from tests.support.bvh_clips import lift_left_turning, write_clip

RATE = 100.0
GAP = 0.07  # m: the feet's least sideways distance in these tests
START = {"left": np.array([0.025, 0.05]), "right": np.array([0.025, -0.05])}  # the soles' xy


def _smooth(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _person_and_schedule() -> tuple[Person, Schedule]:
    """The person's left foot slides 4 cm outward while down (0.2–1.0 s; the robot holds it
    where it stood); the right foot swings 1.2–1.8 s and lands 6 cm inward, 8 cm from the
    person's slid left foot but 4 cm from where the robot's left foot stands."""
    t = np.arange(0.0, 3.0 + 1e-9, 1.0 / RATE)
    n = len(t)
    left_y = 0.05 + 0.04 * _smooth(t, 0.2, 1.0)
    right_y = -0.05 + 0.06 * _smooth(t, 1.25, 1.75)
    lift = 0.03 * np.sin(np.pi * np.clip((t - 1.2) / 0.6, 0.0, 1.0)) ** 2
    parts = {}
    for side, y, z in (("left", left_y, np.zeros(n)), ("right", right_y, lift)):
        parts[f"{side}_ankle"] = np.column_stack([np.zeros(n), y, z])
        parts[f"{side}_toe"] = np.column_stack([np.full(n, 0.05), y, z])
    person = Person(t, parts, 1.0, 1.0, np.zeros((n, 3)), {})
    down = {"left": np.ones(n, bool), "right": ~((t >= 1.2) & (t < 1.8))}
    return person, Schedule(t, down, {s: d.copy() for s, d in down.items()})


def _paths(person, schedule, changes, turn_room=None):
    return foot_paths(person, schedule, START, {"left": 0.0, "right": 0.0}, 1.0, 0.02, GAP,
                      changes, reach=(0.2, 0.2), turn_room=turn_room)


def test_a_step_lands_no_closer_to_the_held_standing_foot_than_the_soles_allow():
    changes = []
    person, schedule = _person_and_schedule()
    out = _paths(person, schedule, changes)
    land = int(round(1.8 * RATE))
    left, right = out["left"].xyz, out["right"].xyz
    assert np.allclose(left[:, :2], [0.025, 0.05])  # held where it stood, not slid
    assert left[land, 1] - right[land, 1] == pytest.approx(GAP, abs=1e-9)  # moved out to it
    assert np.allclose(right[land:, :2], right[land, :2])  # and held there
    assert any(c.what == "feet apart" and "standing foot" in c.detail for c in changes)
    # the person's own feet were never closer than GAP: the old check saw nothing
    gap = person["left_ankle"][:, 1] - person["right_ankle"][:, 1]
    assert gap.min() > GAP


def test_a_landing_turns_within_what_the_hips_yaw_ranges_allow():
    """The person's landing foot turned 0.5 rad against the standing one; the hips allow 0.2."""
    person, schedule = _person_and_schedule()
    turn = 0.5 * _smooth(person.t, 1.25, 1.75)
    person.turns["right_ankle"] = np.array([[[np.cos(a), -np.sin(a), 0.0],
                                             [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]]
                                            for a in turn])
    room = {"left": (-0.2, 0.2), "right": (-0.2, 0.2)}
    for given, landed in ((None, 0.5), (room, 0.2)):
        changes = []
        out = _paths(person, schedule, changes, turn_room=given)
        yaw = out["right"].yaw
        assert yaw[int(round(1.8 * RATE))] - out["left"].yaw[0] == pytest.approx(landed,
                                                                                 abs=1e-9)
        assert any(c.what == "steps turned less" for c in changes) == (given is not None)


def test_turn_room_is_the_two_hips_yaw_ranges():
    parts = find_parts(load_robot(CONFIGS / "poppy_humanoid.yaml"), {})
    (lo_l, hi_l), (lo_r, hi_r) = parts.yaw_range["left"], parts.yaw_range["right"]
    room = _turn_room(parts, Options(hip_turn=1.0))
    assert room["left"] == pytest.approx((lo_l - hi_r, hi_l - lo_r))
    assert room["right"] == pytest.approx((lo_r - hi_l, hi_r - lo_l))


def test_a_planned_swing_turn_is_kept_within_the_hips(tmp_path):
    """The person's swing foot turns 0.6 rad out; an OP3 whose hips turn ±0.15 rad lands it
    turned within their room, reported."""
    path = write_clip(tmp_path / "turn.bvh", lift_left_turning, 2.5)
    clip = read_bvh(path)
    m = resolve(clip.names, None, path)
    parts = find_parts(load_robot(CONFIGS / "op3.yaml"), {})
    narrow = dataclasses.replace(parts, yaw_range={"left": (-0.15, 0.15),
                                                   "right": (-0.15, 0.15)})
    opts = Options(turn_rate=np.inf)
    for p, most in ((parts, 0.6), (narrow, _turn_room(narrow, opts)["left"][1])):
        plan = make_plan(clip, m, p, opts)
        rel = plan.feet["left"].yaw[-1] - plan.feet["right"].yaw[-1]
        assert rel == pytest.approx(most, abs=1e-6)
        assert any(c.what == "steps turned less" for c in plan.changes) == (p is narrow)


def _inradius(poly: np.ndarray) -> float:
    """The largest circle inside a convex polygon (a linear program over its edges)."""
    edges = polygon_edges(poly)
    a = [[-nx, -ny, 1.0] for _, _, nx, ny in edges]  # n·p ≥ n·a + r
    b = [-(nx * ax + ny * ay) for ax, ay, nx, ny in edges]
    res = linprog([0.0, 0.0, -1.0], A_ub=a, b_ub=b, bounds=[(None, None)] * 3)
    return float(res.x[2])


def test_one_narrow_sole_is_a_strip_along_its_middle_not_its_centroid():
    """Shrunk by more than its inradius a sole would be its centroid; the ZMP's reference
    region is then a strip along the sole, 4 mm less deep inside it than it can be."""
    parts = find_parts(load_robot(CONFIGS / "poppy_humanoid.yaml"), {})
    sole = parts.feet["left"].polygon
    assert polygon_area(shrink(sole, 0.035)) < 1e-10  # the margin alone leaves its centroid
    region = _inner(sole, 0.035)
    assert len(region) >= 3
    assert np.ptp(region[:, 0]) > 0.4 * np.ptp(sole[:, 0])  # along the sole's length
    deep = min(signed_margin(sole, p) for p in region)  # how far inside its corners are
    assert 0.01 < deep <= _inradius(sole) - 0.004 + 1e-9
    # as deep as it can be, less 4 mm:
    assert polygon_area(shrink(sole, deep + 0.004 + 5e-4)) < 1e-10
    wide = shrink(sole, 0.01)  # a margin the sole has room for: shrunk by it as before
    assert np.allclose(_inner(sole, 0.01), wide)


def test_a_sole_with_room_for_the_margin_is_shrunk_by_it():
    sole = find_parts(load_robot(CONFIGS / "op3.yaml"), {}).feet["left"].polygon
    assert np.allclose(_inner(sole, 0.035), shrink(sole, 0.035))
