"""The robot's side of the map: its feet (contacts), hands, head and pelvis, their places at the
start pose, and its leg length."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robotd.core.errors import UserError
from robotd.core.geometry import convex_hull
from robotd.model.one_foot import OneFoot, one_foot
from robotd.model.robot import Contact, Robot
from robotd.model.stance import _side
from robotd.retarget.leg_reach import LegReach, leg_reach
from robotd.solver.consistency import signed_margin

SIDES = ("left", "right")


@dataclass(frozen=True)
class Parts:
    """Names and start placements (world, at robot.q0) of the parts the tracks drive."""

    feet: dict[str, Contact]  # side → contact
    hands: dict[str, str]  # side → frame name (missing when the robot has none)
    head: str | None
    pelvis: str  # the base link's frame
    placement: dict[str, pin.SE3]  # frame name → start placement
    com: np.ndarray
    leg: float  # m, hip joint to sole along the chain (straight)
    # m: how far the capture point can be inside one sole (from its centre to its nearest edge,
    # the narrower foot) beyond the margin the solver keeps it inside the support
    # (control.balance zmp_margin + capture_margin); negative: the robot cannot stand on one
    # foot under its solver (every tick on one foot would need the capture point off the sole)
    one_foot_room: float = float("inf")
    # side → (least, most) yaw of the sole against the base its joints about the vertical allow
    # from the start pose (rad; None: no joint range bounds it)
    yaw_range: dict[str, tuple[float, float]] | None = None
    # how far the pelvis can drop and the CoM move with both soles fixed at the start, the legs
    # within a share of their ranges (None: not found)
    reach: LegReach | None = None
    # the foot whose servos, as springs, do not hold the robot on it alone (the weaker one;
    # `robotd.model.one_foot`); None: both feet hold it
    too_soft: OneFoot | None = None

    def sole(self, side: str) -> pin.SE3:
        return self.placement[self.feet[side].frame]


def _by_side(names: list[str], side: str) -> list[str]:
    return [n for n in names if _side(n) == side[0]]


def find_parts(robot: Robot, given: dict[str, str]) -> Parts:
    """Feet from the contacts (by side in their names unless `given`), hands and head from the
    frames named so, pelvis the base link; one UserError line for a name the map gives that the
    robot lacks."""
    if robot.fixed_base:
        raise UserError(f"{robot.path}: model.fixed_base: a fixed-base robot cannot play a "
                        "person's steps (expected a free-floating humanoid with two foot contacts)")
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q0)
    contacts = {c.name: c for c in robot.contacts}
    frames = [f.name for f in model.frames if f.type in (pin.FrameType.OP_FRAME,
                                                          pin.FrameType.BODY)]
    feet: dict[str, Contact] = {}
    for side in SIDES:
        name = given.get(f"{side}_foot")
        if name is not None:
            if name not in contacts:
                raise UserError(f"map robot.{side}_foot: no such contact in {robot.path} "
                                f"(got {name!r}, expected one of {', '.join(contacts)})")
            feet[side] = contacts[name]
            continue
        found = _by_side(list(contacts), side) or [c for c in contacts
                                                  if _side(contacts[c].frame) == side[0]]
        if len(found) != 1:
            raise UserError(f"{robot.path}: contacts: the retargeter needs one foot contact per "
                            f"side (got {len(found)} for the {side}: {', '.join(found) or 'none'}"
                            f", expected e.g. l_foot and r_foot, or a map's robot.{side}_foot)")
        feet[side] = contacts[found[0]]
    hands = {}
    for side in SIDES:
        name = given.get(f"{side}_hand")
        cands = [name] if name else [n for n in _by_side(frames, side) if "hand" in n.lower()]
        if name and name not in frames:
            raise UserError(f"map robot.{side}_hand: no such frame in {robot.path} (got "
                            f"{name!r})")
        if cands:
            hands[side] = cands[0]
    head = given.get("head") or next((n for n in frames if n.lower() == "head"), None)
    if head is not None and head not in frames:
        raise UserError(f"map robot.head: no such frame in {robot.path} (got {head!r})")
    pelvis = given.get("pelvis") or _base_link(model)
    placement = {n: data.oMf[model.getFrameId(n)].copy()
                 for n in {feet["left"].frame, feet["right"].frame, pelvis, *hands.values(),
                           *([head] if head else [])}}
    com = pin.centerOfMass(model, data, robot.q0).copy()
    leg = float(np.mean([_chain_length(model, model.createData(), robot.q0, feet[s].frame_id)
                         for s in SIDES]))
    balance = robot.config.control.balance
    room = min(_half_width(feet[s].polygon) for s in SIDES) - (balance.zmp_margin
                                                                + balance.capture_margin)
    ranges = {s: _yaw_range(robot, data, feet[s].frame_id) for s in SIDES}
    yaw_range = None if any(r is None for r in ranges.values()) else ranges
    reach = leg_reach(robot, [feet[s] for s in SIDES])
    names = {feet[s].name for s in SIDES}
    soft = [f for f in one_foot(robot) if f.contact in names and not f.holds]
    too_soft = min(soft, key=lambda f: f.margin) if soft else None
    return Parts(feet, hands, head, pelvis, placement, com, leg, room, yaw_range, reach,
                 too_soft)


def _yaw_range(robot: Robot, data: pin.Data, fid: int, vertical: float = 0.8
               ) -> tuple[float, float] | None:
    """How far the sole can turn about the vertical against the base at the start pose: the sum,
    over the joints of its chain whose axis is within acos(`vertical`) of the vertical, of each
    one's range from its start angle (turned into the sole's yaw by the axis's sign); None when
    there is no such joint or its range is unbounded."""
    model = robot.model
    pin.computeJointJacobians(model, data, robot.q0)
    jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    lo, hi, found = 0.0, 0.0, False
    for joint in robot.joints:
        wz = float(jac[5, joint.idx_v])
        if abs(wz) < vertical:
            continue
        q0 = float(robot.q0[joint.idx_q])
        a, b = wz * (joint.lower - q0), wz * (joint.upper - q0)
        lo, hi, found = lo + min(a, b), hi + max(a, b), True
    return (lo, hi) if found and np.isfinite(lo) and np.isfinite(hi) else None


def _half_width(polygon: np.ndarray) -> float:
    """The distance from a sole polygon's centroid to its nearest edge."""
    hull = convex_hull(np.asarray(polygon, dtype=float))
    return max(0.0, signed_margin(hull, hull.mean(axis=0)))


def _base_link(model: pin.Model) -> str:
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == 1:
            return f.name
    return model.frames[1].name


def _chain_length(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int) -> float:
    """Hip to sole with the leg straight: the distance from the leg's first joint below the
    base to the sole frame at the model's neutral joint angles."""
    q = q.copy()
    q[7:] = pin.neutral(model)[7:]
    pin.framesForwardKinematics(model, data, q)
    j = model.frames[fid].parentJoint
    while model.parents[j] > 1:
        j = model.parents[j]
    length = float(np.linalg.norm(data.oMf[fid].translation - data.oMi[j].translation))
    return length
