"""Whether a robot's servos hold it up on one sole without feedback.

Position servos are springs (`robotd.model.actuators`: torque = kp (goal − q)). On one sole
flat on the ground, the body is a chain of springs standing on that sole, and gravity pulls a
chain over: a small motion x of the servo joints about a pose changes the potential energy by

    ΔU = ½ xᵀ (K + M g ∇²z_com) x,

K the servos' stiffnesses (diagonal), M g z_com gravity's potential with the sole held where
it is. The goals that hold the pose (gravity's torque met by the springs' deflection, as
`robotd.motion.compliance` leads them) make it an equilibrium; it is a stable one only if
K + M g ∇²z_com is positive definite. Its smallest eigenvalue is the margin [N·m/rad]: negative,
some combination of the joints (the mode: the stance ankle and knee pitching together, on a
tall robot with soft legs) gives way under gravity whatever goals are sent, and a motion
streamed open loop (robotd reads no IMU) cannot stay on that sole. Two soles down close the
chain and are far stiffer; this is about standing on one. (The servos' dry friction holds a
small lean against a negative margin; beyond that lean the body falls.)

The Hessian is central differences of the gradient of z_com along the joint motions that keep
the sole in place, the gradient from Pinocchio's Jacobians: the base's twist that keeps the
sole still, v_b = −J_b⁻¹ J_j ẋ (J the sole frame's Jacobian split into the base's six columns and
the joints'), gives ż_com = (J_com,j − J_com,b J_b⁻¹ J_j) ẋ. Only the servo joints move; passive
and mimic joints stay where the pose has them. Evaluated at the start pose, where the CoM is
not over that sole; over the sole (the CoM moved there by the legs) the margin differs by about
a tenth of the gravity term on the shipped robots.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robotd.model.actuators import actuator_figures
from robotd.model.robot import Robot

STEP = 1e-4  # rad: the central differences' step
MODE_JOINTS = 3  # joints named for the mode, the largest share first


class OneFoot(NamedTuple):
    """Standing on one contact's sole: the margin and the joints of its weakest combination."""

    contact: str
    margin: float  # N·m/rad: the smallest eigenvalue of K + M g ∇²z_com
    mode: tuple[str, ...]  # the joints with the largest shares of that combination

    @property
    def holds(self) -> bool:
        """Whether the servos hold the robot on this sole (a positive margin)."""
        return self.margin > 0


def one_foot(robot: Robot, q: np.ndarray | None = None) -> list[OneFoot]:
    """Each contact's sole as the only one down, at pose `q` (default the start pose): its
    margin and mode. Empty for a fixed-base robot or one without servo joints."""
    joints = [j for j in robot.joints if j.servo is not None]
    if robot.fixed_base or not joints or not robot.contacts:
        return []
    model = robot.model
    data = model.createData()
    q = robot.q0 if q is None else q
    cols = np.array([j.idx_v for j in joints])
    k = np.array([actuator_figures(robot, j).kp for j in joints])
    weight = robot.mass * float(np.linalg.norm(model.gravity.linear))
    out = []
    for contact in robot.contacts:
        hess = _hessian(model, data, q, contact.frame_id, cols)
        values, vectors = np.linalg.eigh(np.diag(k) + weight * hess)
        share = np.abs(vectors[:, 0])
        mode = tuple(joints[i].name for i in np.argsort(-share)[:MODE_JOINTS])
        out.append(OneFoot(contact.name, float(values[0]), mode))
    return out


def _hessian(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int,
             cols: np.ndarray) -> np.ndarray:
    """∇²z_com over the joints `cols` (v indices) with `frame` held where it is at `q`."""
    pin.framesForwardKinematics(model, data, q)
    sole = data.oMf[frame].copy()
    n = len(cols)
    hess = np.zeros((n, n))
    for i in range(n):
        dx = np.zeros(model.nv)
        dx[cols[i]] = STEP
        plus = _gradient(model, data, _held(model, data, pin.integrate(model, q, dx), frame,
                                            sole), frame, cols)
        minus = _gradient(model, data, _held(model, data, pin.integrate(model, q, -dx), frame,
                                             sole), frame, cols)
        hess[i] = (plus - minus) / (2 * STEP)
    return (hess + hess.T) / 2


def _held(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int,
          sole: pin.SE3) -> np.ndarray:
    """`q` with its base placed so that `frame` is at `sole` (the joints as they are)."""
    q = q.copy()
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3.Identity())
    pin.framesForwardKinematics(model, data, q)
    q[:7] = pin.SE3ToXYZQUAT(sole * data.oMf[frame].inverse())
    return q


def _gradient(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int,
              cols: np.ndarray) -> np.ndarray:
    """∂z_com/∂x over the joints `cols`, the base moving so that `frame` stays still."""
    jcom = pin.jacobianCenterOfMass(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jsole = pin.getFrameJacobian(model, data, frame, pin.LOCAL)
    base = np.linalg.solve(jsole[:, :6], jsole[:, cols])  # v_b = −base ẋ
    return jcom[2, cols] - jcom[2, :6] @ base
