"""The legs' reach with both soles down (robotd.retarget.leg_reach)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robotd.model import load_robot
from robotd.retarget.leg_reach import leg_reach, make_legs, pose
from robotd.retarget.robot_parts import SIDES, find_parts
from tests.conftest import CONFIGS


@pytest.mark.parametrize("config", ["op3", "poppy_humanoid"])
def test_found_drop_keeps_the_joints_in_range_and_the_soles_in_place(config):
    robot = load_robot(CONFIGS / f"{config}.yaml")
    feet = [find_parts(robot, {}).feet[s] for s in SIDES]
    reach = leg_reach(robot, feet)
    assert 0.0 < reach.drop <= reach.base_drop < robot.q0[2]
    legs = make_legs(robot, feet, reach.share)
    model, data = robot.model, robot.model.createData()
    com0 = pin.centerOfMass(model, data, robot.q0)[:2].copy()
    q = pose(legs, com0, -reach.base_drop)
    assert q is not None
    pin.framesForwardKinematics(model, data, q)
    assert q[2] == pytest.approx(robot.q0[2] - reach.base_drop, abs=1e-5)
    # the drop is the CoM's (what the plan's CoM height follows), less than the base's: the legs
    # fold under it
    z0 = pin.centerOfMass(model, model.createData(), robot.q0)[2]
    assert z0 - pin.centerOfMass(model, data, q)[2] == pytest.approx(reach.drop, abs=1e-5)
    for joint in robot.joints:  # every joint within its range, and within the share of its room
        a, q_0 = float(q[joint.idx_q]), float(robot.q0[joint.idx_q])
        assert joint.lower <= a <= joint.upper, joint.name
        assert q_0 - reach.share * (q_0 - joint.lower) - 1e-9 <= a, joint.name
        assert a <= q_0 + reach.share * (joint.upper - q_0) + 1e-9, joint.name
    start = model.createData()
    pin.framesForwardKinematics(model, start, robot.q0)
    for c in feet:  # the soles where they were, flat as they were
        now, was = data.oMf[c.frame_id], start.oMf[c.frame_id]
        assert np.linalg.norm(now.translation - was.translation) < 1e-4
        assert np.linalg.norm(pin.log3(now.rotation.T @ was.rotation)) < 1e-4
    assert np.linalg.norm(pin.centerOfMass(model, data, q)[:2] - com0) < 1e-4
    # a little deeper is out of reach; the CoM box holds the start and shrinks no wider lower
    assert pose(legs, com0, -reach.base_drop - 2e-3) is None
    box = reach.box(0.0)
    assert box[0] <= 0.0 <= box[1] and box[2] <= 0.0 <= box[3]
    assert np.all(reach.box(10.0) == reach.box(reach.drop))


@pytest.mark.parametrize("config", ["op3", "poppy_humanoid"])
def test_found_turn_keeps_the_joints_in_range_and_the_soles_in_place(config):
    """How far the base turns about the vertical with both soles down: a pose at the found yaw
    keeps the soles and the joints' share, a little further is out of reach. A humanoid with
    6-DoF legs turns its pelvis far; one without ankle roll (the Poppy) hardly at all."""
    robot = load_robot(CONFIGS / f"{config}.yaml")
    feet = [find_parts(robot, {}).feet[s] for s in SIDES]
    reach = leg_reach(robot, feet)
    less, more = reach.yaw
    assert less < 0.0 < more
    legs = make_legs(robot, feet, reach.share)
    model, data = robot.model, robot.model.createData()
    com0 = pin.centerOfMass(model, data, robot.q0)[:2].copy()
    start = model.createData()
    pin.framesForwardKinematics(model, start, robot.q0)
    for yaw in reach.yaw:
        q = pose(legs, com0, 0.0, yaw)
        assert q is not None
        pin.framesForwardKinematics(model, data, q)
        turned = pin.XYZQUATToSE3(q[:7]).rotation @ pin.XYZQUATToSE3(robot.q0[:7]).rotation.T
        assert pin.rpy.matrixToRpy(turned)[2] == pytest.approx(yaw, abs=1e-9)
        for c in feet:
            now, was = data.oMf[c.frame_id], start.oMf[c.frame_id]
            assert np.linalg.norm(now.translation - was.translation) < 1e-4
            assert np.linalg.norm(pin.log3(now.rotation.T @ was.rotation)) < 1e-4
        assert pose(legs, com0, 0.0, yaw + np.sign(yaw) * 2e-3) is None
    if config == "poppy_humanoid":
        assert max(-less, more) < 0.05
    else:
        assert min(-less, more) > 0.3


def test_a_reach_box_of_no_width_cuts_the_support_to_a_strip():
    """A robot that cannot sway sideways with both soles down (no ankle roll): the ZMP
    reference's support is cut to a 2 mm strip about the box's middle, not left whole."""
    from robotd.core.geometry import polygon_area
    from robotd.retarget.plan import _clip_box

    square = np.array([[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]])
    cut = _clip_box(square, np.array([-0.02, 0.03, 0.01, 0.01]))
    assert polygon_area(cut) > 0
    assert cut[:, 1].min() == pytest.approx(0.009) and cut[:, 1].max() == pytest.approx(0.011)
    assert cut[:, 0].min() == pytest.approx(-0.02) and cut[:, 0].max() == pytest.approx(0.03)
    away = _clip_box(square, np.array([0.2, 0.3, 0.0, 0.01]))  # nothing of it inside: whole
    assert np.array_equal(away, square)
