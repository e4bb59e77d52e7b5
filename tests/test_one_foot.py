"""Whether the servos, as springs, hold a robot up on one sole (`robotd.model.one_foot`): a body on
one leg worked by hand, the Hessian against gravity's potential differenced directly (positions
only, no Jacobians), and the shipped robots: the OP3 holds, the Poppy Humanoid's legs at their
configured gain give way and hold from a stiffer one."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robotd.model import load_robot
from robotd.model.actuators import actuator_figures
from robotd.model.one_foot import one_foot
from tests.conftest import CONFIGS
from tests.support.small_robots import MINI, one_link_arm, write_yaml

G = 9.81


@pytest.mark.parametrize("kp", [0.05, 0.2, 1.0])
def test_a_body_on_one_leg_matches_the_stiffness_worked_by_hand(tmp_path, kp):
    """MINI on one sole: its stance leg is fixed with the sole, so the stance hip turns the body
    (1 kg, 5 cm above the hip axes) and the other leg (0.2 kg, 10 cm below its hip) about the
    stance hip's axis, and the other hip turns that leg. Gravity's stiffness over (stance hip,
    other hip) is g [[−0.05 + 0.02, ±0.02], [±0.02, 0.02]] N·m/rad; each servo adds kp."""
    robot = load_robot(write_yaml(tmp_path / "mini.yaml", MINI | {"sim": {"actuator": {"kp": kp}}}))
    c = 0.2 * 0.1 * G
    expected = np.linalg.eigvalsh(np.array([[kp - 1.0 * 0.05 * G + c, -c], [-c, kp + c]]))[0]
    found = {f.contact: f for f in one_foot(robot)}
    assert set(found) == {"l_foot", "r_foot"}
    for side, f in found.items():
        assert f.margin == pytest.approx(expected, abs=1e-6)
        assert f.holds == (expected > 0)
        assert f.mode[0] == f"{side[0]}_hip"  # the stance hip carries the body


def _direct_margin(robot, contact) -> float:
    """The smallest eigenvalue of K + ∇²(M g z_com), the Hessian by four-point second differences
    of the CoM's height itself, the base placed each time so that the sole stays where it is."""
    model = robot.model
    data = model.createData()
    q0 = robot.q0
    pin.framesForwardKinematics(model, data, q0)
    sole = data.oMf[contact.frame_id].copy()
    joints = [j for j in robot.joints if j.servo is not None]

    def height(x: np.ndarray) -> float:
        q = q0.copy()
        for j, d in zip(joints, x, strict=True):
            q[j.idx_q] += d
        q[:7] = pin.SE3ToXYZQUAT(pin.SE3.Identity())
        pin.framesForwardKinematics(model, data, q)
        base = sole * data.oMf[contact.frame_id].inverse()
        return float(base.act(pin.centerOfMass(model, data, q))[2])

    n, h = len(joints), 1e-4
    step = np.eye(n) * h
    hess = np.zeros((n, n))
    for a in range(n):
        for b in range(a, n):
            hess[a, b] = hess[b, a] = (
                height(step[a] + step[b]) - height(step[a] - step[b])
                - height(step[b] - step[a]) + height(-step[a] - step[b])) / (4 * h * h)
    k = np.diag([actuator_figures(robot, j).kp for j in joints])
    return float(np.linalg.eigvalsh(k + robot.mass * G * hess)[0])


@pytest.mark.parametrize("config", ["op3.yaml", "poppy_humanoid.yaml"])
def test_the_margin_is_gravitys_potential_differenced_directly(config):
    robot = load_robot(CONFIGS / config)
    found = {f.contact: f for f in one_foot(robot)}
    for contact in robot.contacts:
        assert found[contact.name].margin == pytest.approx(_direct_margin(robot, contact),
                                                           abs=0.02)


def test_the_op3_holds_on_one_foot_and_the_poppy_needs_stiffer_legs(tmp_path):
    """The OP3's XM430s hold it on either foot. The Poppy's legs at P 64 (its config) give way
    on one foot, its stance ankle and knee pitching together; at P 96 they hold it."""
    op3 = one_foot(load_robot(CONFIGS / "op3.yaml"))
    assert len(op3) == 2 and all(f.holds and f.margin > 5 for f in op3)
    text = (CONFIGS / "poppy_humanoid.yaml").read_text()
    assert text.count("gains: {p: 64}") == 10
    for p, holds in ((64, False), (96, True)):
        path = tmp_path / f"poppy_{p}.yaml"
        path.write_text(text.replace("gains: {p: 64}", f"gains: {{p: {p}}}"))
        poppy = one_foot(load_robot(path))
        assert len(poppy) == 2 and all(f.holds == holds for f in poppy), poppy
        if not holds:
            for f in poppy:
                assert set(f.mode[:2]) == {f"{f.contact[0]}_ankle_y", f"{f.contact[0]}_knee_y"}


def test_a_fixed_base_robot_has_no_stance(tmp_path):
    arm = load_robot(one_link_arm(tmp_path / "arm.yaml",
                                  "{id: 3, servo: XL430-W250, range: [-1.5, 1.5]}"))
    assert one_foot(arm) == []


def _pogo(tmp_path, kp: float):
    """A 1 kg body 0.3 m above one ankle (pitch) on a 30 cm square sole: on that sole the
    margin is kp − m g h = kp − 2.943 N·m/rad (the foot does not move)."""
    return load_robot(write_yaml(tmp_path / f"pogo_{kp:g}.yaml", {
        "name": "pogo",
        "model": {"links": [
            {"name": "body", "mass": 1.0, "com": [0, 0, 0],
             "inertia": [0.01, 0, 0, 0.01, 0, 0.01]},
            {"name": "foot", "parent": "body",
             "joint": {"name": "ankle", "type": "revolute", "axis": [0, 1, 0],
                       "xyz": [0, 0, -0.3], "limit": [-1.0, 1.0]},
             "mass": 0.05, "com": [0, 0, -0.01], "inertia": [1e-5, 0, 0, 1e-5, 0, 1e-5]}]},
        "frames": {"sole": {"parent": "foot", "xyz": [0, 0, -0.02]}},
        "contacts": {"foot": {"frame": "sole", "rectangle": {"size": [0.3, 0.3]}, "mu": 1.0}},
        "joints": {"ankle": {"id": 1, "servo": "XM430-W350", "range": [-1.0, 1.0]}},
        "sim": {"actuator": {"kp": kp}},
    }))


@pytest.mark.parametrize("share", [0.7, 1.3])
def test_in_physics_the_body_falls_exactly_when_the_margin_is_negative(tmp_path, share):
    """MuJoCo: the pogo tilted 0.1 rad, its foot flat, the servo's goal upright. At 0.7 of
    m g h the margin is negative and the body falls over; at 1.3 of it the margin is positive
    and the body stays within its first tilt. (The tilt is past the
    servo's dry friction, 0.03 N·m, which holds a lean of 0.03 rad either way.)"""
    mujoco = pytest.importorskip("mujoco")  # noqa: F841 - the simulation's extra
    from robotd.sim import SimWorld  # lazy: mujoco, the sim extra

    robot = _pogo(tmp_path, share * 1.0 * G * 0.3)
    (f,) = one_foot(robot)
    assert f.margin == pytest.approx((share - 1) * G * 0.3, abs=1e-6)
    model, data = robot.model, robot.model.createData()
    contact = robot.contacts[0]
    pin.framesForwardKinematics(model, data, robot.q0)
    sole = data.oMf[contact.frame_id].copy()
    q = robot.q0.copy()
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3.Identity())
    q[robot.joint("ankle").idx_q] = -0.1
    pin.framesForwardKinematics(model, data, q)
    base = sole * data.oMf[contact.frame_id].inverse()  # the foot flat where it stood
    q[:7] = pin.SE3ToXYZQUAT(base)
    assert pin.log3(base.rotation)[1] == pytest.approx(0.1)  # the body tilted 0.1 rad
    pin.framesForwardKinematics(model, data, q)
    assert np.allclose(data.oMf[contact.frame_id].homogeneous, sole.homogeneous, atol=1e-9)
    world = SimWorld(robot)
    world.place(q)
    world.set_goals(np.zeros(1))
    world.set_torque(True)
    tilts = []  # the body's, from the vertical
    for k in range(1, 31):
        world.advance(0.1 * k)
        tilts.append(float(np.arccos(min(1.0, world.sample().upright))))
    if f.holds:
        assert max(tilts) < 0.101, tilts
    else:
        assert tilts[-1] > 0.4, tilts  # four times its first tilt, and growing
