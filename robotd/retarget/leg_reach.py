"""How far the robot's CoM and base can move with both soles held flat where they stand.

From the start pose (robot.q0), the robot is posed by damped Gauss–Newton (Pinocchio's frame
and CoM Jacobians, log6) with the two soles at their start placements, the base's orientation
given (the start's, or turned about the vertical), and a goal for the base's height and the
CoM's ground point: the base's position and every joint move, the smallest change that does
it. A goal is reachable when that converges with every joint within `share` of its room from
its start angle to each bound of its configured range (robot.joints, the ranges the solver
keeps; the model's limits for a joint the config does not range). The largest reachable goal
each way is found by bisection: down (how far the base can drop, the CoM over the same point;
the reach is reported by the CoM's drop there, which the plan's CoM height follows), at a few
drops forward, back, left and right (where the CoM can go), and how far the base can turn about
the vertical, the CoM where it was. The rest of each range (1 − share) is left for the solver's
balance.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robotd.model.robot import Contact, Robot

AXES = ((0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0))  # back, forward, right, left: (axis, sign)
SOLE_WEIGHT = 100.0  # the soles' rows against the CoM's and the base height's
TOL = 1e-5  # m (and rad): a goal is met when every row's error is below it


@dataclass(frozen=True)
class LegReach:
    """The reach with both soles fixed from the start pose (world axes, displacements from the
    start)."""

    share: float  # the share of each joint's room from its start angle that was allowed
    drop: float  # m the CoM can sink (≥ 0) over the same point: its drop at `base_drop`
    base_drop: float  # m the base can sink (≥ 0), the CoM over the same point
    drops: np.ndarray  # K CoM drops (m, 0 … `drop`) at which the CoM's reach was found
    com_box: np.ndarray  # K × 4: the CoM's least x, most x, least y, most y displacement from
    # its start (m) at each drop
    yaw: tuple[float, float]  # rad the base can turn about the vertical (≤ 0, ≥ 0), the CoM
    # held

    def box(self, drop: float | np.ndarray) -> np.ndarray:
        """The CoM's (least x, most x, least y, most y) displacement at a drop (m, ≥ 0; or N
        drops: N × 4), interpolated between the drops found (held beyond the deepest)."""
        d = np.clip(np.asarray(drop, dtype=float), 0.0, float(self.drops[-1]))
        return np.stack([np.interp(d, self.drops, self.com_box[:, k]) for k in range(4)],
                        axis=-1)


@dataclass(frozen=True)
class Legs:
    """The model pieces the pose solve works on."""

    model: pin.Model
    data: pin.Data
    q0: np.ndarray
    soles: list[int]  # frame ids
    targets: list[pin.SE3]  # the soles' start placements
    v: np.ndarray  # velocity indices moved: the base's translation, then the 1-DoF joints
    q: np.ndarray  # configuration indices of those joints
    lo: np.ndarray  # the allowed angle of each joint, from the share of its room
    hi: np.ndarray


def leg_reach(robot: Robot, feet: list[Contact], share: float = 0.7, max_drop: float = 0.5,
              levels: int = 3, tol: float = 1e-4, max_yaw: float = 1.0) -> LegReach:
    """The reach (see the module) with the soles of `feet` fixed: bisection to `tol` (m) of the
    largest drop (at most `max_drop` of the base's height over the soles), at `levels` drops
    from 0 to it of the CoM's largest displacement each way horizontally (at most that height),
    and (to `tol` rad, at most `max_yaw`) of the base's largest turn each way."""
    legs = make_legs(robot, feet, share)
    com0 = pin.centerOfMass(legs.model, legs.data, legs.q0)[:2].copy()
    height = float(robot.q0[2] - np.mean([t.translation[2] for t in legs.targets]))
    drop = _bisect(lambda s: pose(legs, com0, -s), max_drop * height, tol)
    drops = np.linspace(0.0, drop, max(levels, 1)) if drop > 0 else np.zeros(1)
    z0 = float(pin.centerOfMass(legs.model, legs.data, legs.q0)[2])
    com_drops = np.zeros(len(drops))
    box = np.zeros((len(drops), 4))
    for i, dz in enumerate(drops):
        q = pose(legs, com0, -dz)
        if q is not None:
            com_drops[i] = z0 - float(pin.centerOfMass(legs.model, legs.data, q)[2])
        for k, (axis, sign) in enumerate(AXES):
            def goal(s: float, axis: int = axis, sign: float = sign, dz: float = dz
                     ) -> np.ndarray | None:
                com = com0.copy()
                com[axis] += sign * s
                return pose(legs, com, -dz)
            box[i, k] = sign * _bisect(goal, height, tol)
    yaw = tuple(sign * _bisect(lambda s, sign=sign: pose(legs, com0, 0.0, sign * s), max_yaw,
                               tol) for sign in (-1.0, 1.0))
    com_drops = np.maximum.accumulate(np.maximum(com_drops, 0.0))  # (increasing, for interp)
    return LegReach(share, float(com_drops[-1]), drop, com_drops, box, yaw)


def make_legs(robot: Robot, feet: list[Contact], share: float) -> Legs:
    """The pieces of a pose solve from robot.q0 with the soles of `feet` held."""
    model = robot.model
    data = model.createData()
    q0 = robot.q0.copy()
    pin.framesForwardKinematics(model, data, q0)
    soles = [c.frame_id for c in feet]
    targets = [data.oMf[f].copy() for f in soles]
    joints = [j for j in range(2, model.njoints) if model.joints[j].nq == model.joints[j].nv == 1]
    q = np.array([model.joints[j].idx_q for j in joints], dtype=int)
    v = np.concatenate([np.arange(3), [model.joints[j].idx_v for j in joints]]).astype(int)
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    for joint in robot.joints:
        lower[joint.idx_q], upper[joint.idx_q] = joint.lower, joint.upper
    start = q0[q]
    lo = start - share * np.maximum(start - lower[q], 0.0)
    hi = start + share * np.maximum(upper[q] - start, 0.0)
    return Legs(model, data, q0, soles, targets, v, q, lo, hi)


def pose(legs: Legs, com_xy: np.ndarray, dz: float, yaw: float = 0.0, iters: int = 40,
         damping: float = 1e-8) -> np.ndarray | None:
    """The configuration with the soles at their start placements, the base's orientation as
    at the start turned `yaw` (rad) about the vertical, the CoM's ground point at `com_xy`
    (world, m) and the base's height `dz` (m) from the start's; None when the robot cannot (no
    convergence, or a joint outside its allowed share of range)."""
    model, data = legs.model, legs.data
    q = legs.q0.copy()
    rot = pin.XYZQUATToSE3(q[:7]).rotation
    z_goal = float(q[2]) + dz
    if yaw:
        base = pin.XYZQUATToSE3(q[:7])
        base.rotation = rot = pin.rpy.rpyToMatrix(0.0, 0.0, yaw) @ base.rotation
        q[:7] = pin.SE3ToXYZQUAT(base)
    for _ in range(iters):
        j_com = pin.jacobianCenterOfMass(model, data, q)[:2, legs.v]  # (and the joints')
        com = data.com[0]
        pin.updateFramePlacements(model, data)
        errs, jacs = [], []
        for fid, target in zip(legs.soles, legs.targets, strict=True):
            gap = data.oMf[fid].actInv(target)  # in the sole's frame
            errs.append(SOLE_WEIGHT * pin.log6(gap).vector)
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL)[:, legs.v]
            jacs.append(SOLE_WEIGHT * pin.Jlog6(gap.inverse()) @ jac)
        j_z = np.zeros((1, len(legs.v)))
        j_z[0, :3] = rot[2]  # the base's linear velocity is in its own frame
        errs += [com_xy - com[:2], [z_goal - float(q[2])]]
        jacs += [j_com, j_z]
        e = np.concatenate(errs)
        if float(np.max(np.abs(e[:-3]))) < SOLE_WEIGHT * TOL and \
                float(np.max(np.abs(e[-3:]))) < TOL:
            break
        j = np.vstack(jacs)
        v = np.zeros(model.nv)
        v[legs.v] = j.T @ np.linalg.solve(j @ j.T + damping * np.eye(len(e)), e)
        q = pin.integrate(model, q, v)
    else:
        return None
    if np.any(q[legs.q] < legs.lo - 1e-9) or np.any(q[legs.q] > legs.hi + 1e-9):
        return None
    return q


def _bisect(ok: Callable[[float], np.ndarray | None], most: float, tol: float) -> float:
    """The largest s in [0, most] with ok(s) not None (ok assumed to hold up to it and to fail
    beyond)."""
    if ok(most) is not None:
        return most
    good, bad = 0.0, most
    while bad - good > tol:
        mid = 0.5 * (good + bad)
        if ok(mid) is not None:
            good = mid
        else:
            bad = mid
    return good
