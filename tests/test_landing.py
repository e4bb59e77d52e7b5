"""A contact made with its sole just off the floor is settled onto it (robotd/motion/landing.py):
the anchor goes to the same point and heading on the floor, level, and the contact rows follow
it exactly; a contact made further from the floor (a foot on a step) stays where it was made."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

from robotd.apps.simulate import simulate
from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.motion.landing import MIN_TIME, REACH, Landing
from robotd.motion.motion import Motion
from robotd.solver import SolverParams
from tests.support.paths import CONFIGS
from tests.support.strict import assert_strict, run, write_choreography


@functools.cache
def op3():
    return load_robot(CONFIGS / "op3.yaml")


def _pose(z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0,
          xy=(0.02, 0.05)) -> pin.SE3:
    rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)
    return pin.SE3(rotation, np.array([xy[0], xy[1], z]))


def _contact():
    return next(c for c in op3().contacts if c.name == "l_foot")


def _tilt(m: pin.SE3) -> float:
    return float(np.arccos(np.clip(m.rotation[2, 2], -1.0, 1.0)))


def test_a_sole_on_the_floor_is_no_landing():
    assert Landing.of(_contact(), _pose(2e-4, roll=1e-3), 1.0, 0.0) is None


@pytest.mark.parametrize("z,roll", [(REACH + 0.005, 0.0), (0.005, 0.3), (-0.03, 0.0)])
def test_a_sole_far_from_the_floor_is_no_landing(z, roll):
    """A foot on a step, or one turned far over: held where the contact was made."""
    assert Landing.of(_contact(), _pose(z, roll=roll), 1.0, 0.0) is None


def test_a_landing_ends_level_on_the_floor_where_the_sole_was_made():
    start = _pose(0.006, roll=0.02, pitch=-0.03, yaw=0.4)
    landing = Landing.of(_contact(), start, 2.0, 0.0)
    assert landing is not None and landing.duration >= MIN_TIME
    assert landing.anchor(2.0).isApprox(start, 1e-12)
    end = landing.anchor(2.0 + landing.duration)
    assert end.translation == pytest.approx([0.02, 0.05, 0.0], abs=1e-12)
    assert _tilt(end) < 1e-9
    heading = np.arctan2(end.rotation[1, 0], end.rotation[0, 0])
    assert heading == pytest.approx(0.4, abs=0.002)
    # minimum jerk: monotone in height, at rest at both ends
    ts = 2.0 + np.linspace(0.0, landing.duration, 41)
    z = np.array([landing.anchor(t).translation[2] for t in ts])
    assert np.all(np.diff(z) <= 1e-15)
    assert abs(z[1] - z[0]) < 0.01 * abs(z[-1] - z[0])
    assert landing.done(2.0 + landing.duration) and not landing.done(2.0)


def test_a_held_tick_does_not_move_the_anchor():
    landing = Landing.of(_contact(), _pose(0.006), 2.0, 0.0)
    later = landing.later(0.01)
    assert later.anchor(2.05).isApprox(landing.anchor(2.04), 1e-12)


def _lift_and_land(path, height: float, roll: float):
    """OP3: the weight over the right foot, the left foot 3 cm up and down to `height` above
    the floor, rolled by `roll`, where its contact is made (as a swing foot the balance held
    up)."""
    tracks = {
        "shift": {"kind": "com_xy", "weight": 3.0, "values": "relative",
                  "keyframes": [[0.0, [0.0, 0.0]], [1.6, [0.008, -0.0475]],
                                [5.4, [0.008, -0.0475]], [6.8, [0.0, 0.0]]]},
        "left_foot": {"target": "l_sole", "kind": "pose", "weight": 3.0, "values": "relative",
                      "keyframes": [[0.0, [0.0] * 6], [2.1, [0.0] * 6],
                                    [2.8, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]],
                                    [3.5, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]],
                                    [4.4, [0.0, 0.0, height, roll, 0.0, 0.0]]]}}
    write_choreography(path, tracks, hold=1.0,
                       contacts=[{"t": 2.0, "contact": "l_foot", "active": False},
                                 {"t": 4.5, "contact": "l_foot", "active": True}])
    return load_choreography(path, op3())


def _sole_after(robot, choreography, params, end: float) -> list[tuple[float, pin.SE3]]:
    """(t, the left sole's placement) after every tick until `end`."""
    motion = Motion(robot, choreography, params)
    poses = []
    while motion.t < end:
        motion.step()
        kin = motion.ws.kin.update(motion.q, motion.v)
        poses.append((motion.t, pin.SE3(kin.placement(_contact().frame_id))))
    return poses


@pytest.mark.slow
def test_a_contact_made_just_off_the_floor_is_settled_onto_it(tmp_path):
    """The left foot's contact made 6 mm up and rolled 0.03 rad: within the landing's time the
    sole is on the floor and level, where it was made in x, y and heading; every tick valid,
    the soles within 0.5 mm of their (moving) anchors."""
    r = op3()
    params = SolverParams.from_robot(r)
    choreography = _lift_and_land(tmp_path / "land.yaml", 0.006, 0.03)
    audit = run(r, choreography, params)
    assert_strict(audit, "landing 6 mm up")
    assert audit.held == 0, audit.lines()
    poses = _sole_after(r, choreography, params, 5.5)
    made = next(m for t, m in poses if t >= 4.5 - 1e-9)
    assert made.translation[2] > 0.004 and _tilt(made) > 0.02, "the contact is made off the floor"
    last = poses[-1][1]
    assert abs(last.translation[2]) < 5e-4 and _tilt(last) < 2e-3
    assert np.linalg.norm(last.translation[:2] - made.translation[:2]) < 1e-3


@pytest.mark.slow
def test_a_contact_made_on_a_step_stays_where_it_was_made(tmp_path):
    """The left foot's contact made 2.5 cm up, level (a foot put on a step): held there."""
    r = op3()
    params = SolverParams.from_robot(r)
    choreography = _lift_and_land(tmp_path / "step.yaml", 0.025, 0.0)
    poses = _sole_after(r, choreography, params, 5.5)
    made = next(m for t, m in poses if t >= 4.5 - 1e-9)
    assert made.translation[2] > REACH
    assert all(np.linalg.norm(m.translation - made.translation) < 5e-4
               for t, m in poses if t >= 4.5)


@pytest.mark.slow
def test_a_settled_landing_stands_still_in_mujoco(tmp_path):
    """In MuJoCo, the left foot's contact made 1.5 cm up and rolled 0.05 rad: the real foot
    lands flat, and the plan's settled sole is where it is, so the foot does not slide after it
    (as made, held in the air, it slid 15 mm and the body leaned to 0.975)."""
    choreography = _lift_and_land(tmp_path / "land.yaml", 0.015, 0.05)
    arrays = simulate(op3(), choreography, consistency=True).arrays
    assert not arrays["fell"] and arrays["upright"].min() > 0.99
    left = list(arrays["contact_names"]).index("l_foot")
    assert arrays["foot_slip"][:, left].max() < 0.003
