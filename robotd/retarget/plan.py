"""From a person to the robot's tracks: scale, schedule, feet, the previewed CoM, the rest.

The CoM path is planned over the whole clip before any solver tick runs: the ZMP reference is
the scaled person's CoM ground point, pulled into the support the robot will have (`support`):
the soles of the feet that are down from `lead` s before to `lag` CoM time constants after each
instant (so it is over the stance foot before the other lifts, and moves onto a landed foot only
once the capture point, which runs ahead of it, can follow: the solver keeps the capture point
inside the support it has now), shrunk by `margin`. The person's timing is stretched where the
robot needs more time: swings shorter than `min_swing` are slowed, and both feet stay down
`dwell` s before each lift-off. ZMP preview control on the cart-table model
(`preview.plan_com`) turns the reference into a CoM path that moves ahead of every contact
change. `kinematic=True` skips all of it: the CoM
track is the scaled person's own (the baseline other retargeters give).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from robotd.core.geometry import convex_hull, polygon_area
from robotd.retarget.bvh import Clip
from robotd.retarget.contacts import Change, Schedule, Thresholds, detect
from robotd.retarget.feet import (
    SIDES,
    FootPath,
    foot_paths,
    landing_errors,
    person_foot,
    person_place,
)
from robotd.retarget.person import Person, make_person, padded
from robotd.retarget.preview import GRAVITY, plan_com
from robotd.retarget.robot_parts import Parts
from robotd.retarget.skeleton_map import SkeletonMap
from robotd.solver.consistency import shrink, signed_margin


@dataclass(frozen=True)
class Options:
    start: float = 0.0  # s of the clip
    end: float | None = None
    speed: float = 1.0
    mirror: bool = False
    kinematic: bool = False
    rate: float = 100.0  # Hz of the plan (and of the report's series)
    key_rate: float = 25.0  # Hz of the written keyframes (lowered to fit limits.keyframes_total)
    step: float = 0.25  # the longest foot-to-foot distance, in robot leg lengths
    reach: float = 0.3  # the farthest a foot lands from its place beside the standing foot, in
    # robot leg lengths, along the standing foot (a step catching up with a slide the robot's
    # held foot did not follow, a long step of a tall person's turn) …
    reach_side: float = 0.12  # … and across it
    clearance: float = 0.06  # the least swing height at mid-swing, in robot leg lengths
    max_lift: float = 0.1  # the highest a foot is lifted, in robot leg lengths
    lead: float = 0.2  # s the ZMP is over the stance foot before the other lifts
    lag: float = 2.2  # after a landing, the ZMP moves onto that foot only this many CoM time
    # constants sqrt(z_c / g) later (0.35 s for the OP3): the capture point, which runs ahead of
    # the ZMP by that time constant, stays over the stance foot until the contact is made
    margin: float = 0.035  # m inside the soles for the ZMP reference (the solver keeps the CoM
    # 30 mm inside its support: SolverParams.zmp_margin + capture_margin)
    dwell: float = 0.8  # s both feet down before each lift-off (0: the person's timing)
    min_swing: float = 2.5  # the shortest swing, in time constants sqrt(leg / g) of the robot's
    # leg (0.42 s for the OP3): a quicker step of the person is slowed to it
    smooth: float = 0.1  # s of moving average on the ZMP reference (within the lead)
    height_down: float = 0.1  # the pelvis may drop at most this many leg lengths
    height_up: float = 0.0  # … and rise at most this many: by default never above the standing
    # pose of the config, whose bent knees keep the legs off their straight (singular) stretch
    # (a CoM raised 8 mm with the weight over one foot straightened the other leg's knee)
    tilt: float = 0.02  # rad: pelvis roll and pitch at most (the base kept near level: the
    # solver holds it within control.balance.max_tilt, and a base at that bound leaves the
    # feet and the CoM too few joints)
    head_tilt: float = 0.1  # rad: the head's roll and pitch against the pelvis at most
    twist: float = 0.3  # rad: pelvis yaw at most this far from the feet's …
    hip_turn: float = 0.85  # … and within this share of each hip's yaw range
    # (`Parts.yaw_range`) from its foot's (the rest is the solver's to balance with)
    lead_in: float = 1.0  # s standing still as in the first frame before the clip
    lead_out: float = 0.5  # s … as in the last frame after it
    land_error: float = 0.015  # m: the horizontal scale is lowered until every landing is
    # this close to the scaled person's …
    min_travel: float = 0.1  # … but never below this share of the scale the feet's spread
    # needs (`step`)
    land_delay: float = 0.08  # s between the foot's path reaching the floor and its contact
    turn_rate: float = 1.0  # rad/s: a swing turns the foot at most this fast on average (the
    # smootherstep peaks at 1.875 / (1 − 2 · 0.15) ≈ 2.7 times that, within an OP3's 4.8 rad/s
    # hip yaw); not in the kinematic baseline


@dataclass
class Plan:
    """Everything at the plan rate (`t`, T samples), in the robot's world frame."""

    t: np.ndarray
    feet: dict[str, FootPath]
    down: dict[str, np.ndarray]  # the robot's schedule, per plan sample
    person_down: dict[str, np.ndarray]
    person_feet: dict[str, np.ndarray]  # where the scaled person's feet were (T × 2)
    com: np.ndarray  # T × 3 (xy planned, z from the pelvis)
    zmp: np.ndarray  # T × 2 the cart-table ZMP of the planned CoM
    zmp_ref: np.ndarray
    person_com: np.ndarray  # T × 2 the scaled person's CoM ground point
    zmp_margin: np.ndarray  # T: the cart-table ZMP inside the true support polygon (m)
    capture_margin: np.ndarray  # T: the planned CoM's capture point inside it (m)
    hands: dict[str, np.ndarray]  # side → T × 3 offsets from the start
    pelvis_rpy: np.ndarray  # T × 3 relative rotation (world axes)
    head_rpy: np.ndarray | None
    travel: float  # the horizontal scale applied on top of the leg scale (≤ 1)
    scale: float
    changes: list[Change] = field(default_factory=list)
    events: list[tuple[float, str, bool]] = field(default_factory=list)
    clip_t: np.ndarray | None = None  # T: the clip's own time [s] shown at each sample


def _resample(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    x2 = x.reshape(len(t_src), -1)
    out = np.column_stack([np.interp(t, t_src, x2[:, k]) for k in range(x2.shape[1])])
    return out.reshape((len(t),) + x.shape[1:])


def _nearest(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    idx = np.clip(np.searchsorted(t_src, t - 1e-9), 0, len(t_src) - 1)
    return x[idx]


def _rpy(turns: np.ndarray) -> np.ndarray:
    out = np.array([pin.rpy.matrixToRpy(r) for r in turns])
    out[:, 2] = np.unwrap(out[:, 2])
    return out


def _person(clip: Clip, m: SkeletonMap, parts: Parts, opts: Options
            ) -> tuple[Person, Schedule, list[Change]]:
    """The person of the clip segment (padded), its contact schedule and the changes so far."""
    dt_clip = clip.frame_time
    first = int(round(opts.start / dt_clip))
    last = None if opts.end is None else int(round(opts.end / dt_clip)) + 1
    person = padded(make_person(clip, m, parts.leg, first=first, last=last, speed=opts.speed,
                                mirror=opts.mirror), opts.lead_in, opts.lead_out)
    schedule = detect(person, parts.leg, Thresholds())
    changes = list(schedule.changes)
    refusal = "" if opts.kinematic else _one_foot_refusal(parts)
    if refusal:
        _both_feet_down(schedule, refusal, changes)
    if not opts.kinematic and opts.min_swing > 0:
        person, schedule = _slow_swings(person, schedule,
                                        opts.min_swing * np.sqrt(parts.leg / GRAVITY), changes)
    if not opts.kinematic and opts.dwell > 0:
        person, schedule = _dwell(person, schedule, opts.dwell, changes)
    return person, schedule, changes


def _both_feet_down(schedule: Schedule, refusal: str, changes: list[Change]) -> None:
    """A robot that cannot stand on one foot (`refusal`: why, from `_one_foot_refusal`): every
    step of the person becomes a weight shift, both feet down throughout (reported)."""
    t = schedule.t
    lifts = sum(1 for side in SIDES for _, _, down in schedule.phases(side) if not down)
    if not lifts:
        return
    for side in SIDES:
        schedule.robot[side][:] = True
    changes.append(Change(float(t[0]), float(t[-1]), "no single support",
                          f"{refusal}: the {lifts} steps done with both feet down"))


def _one_foot_refusal(parts: Parts) -> str:
    """Why the robot cannot stand on one foot ('' when it can): its soles leave no room for the
    solver's capture margin (`Parts.one_foot_room`), or its servos, as springs, do not hold it
    up on one sole (`Parts.too_soft`), or both."""
    why = []
    if parts.one_foot_room < 0:
        why.append(f"the robot's soles are {1e3 * -parts.one_foot_room:.0f} mm too narrow for "
                   "the solver's capture margin on one foot (control.balance zmp_margin + "
                   "capture_margin)")
    soft = parts.too_soft
    if soft is not None:
        why.append(f"on {soft.contact} alone its servos are {-soft.margin:.1f} N·m/rad too soft "
                   f"to hold it up against gravity ({', '.join(soft.mode)} give way, whatever "
                   "their goals; stiffer servo gains there would hold it)")
    return "; and ".join(why)


def _pelvis_height(person: Person, t: np.ndarray, parts: Parts, opts: Options,
                   changes: list[Change]) -> np.ndarray:
    """The pelvis's rise over time, held within the height bounds and (planned) the drop the
    legs can make with both soles down (`Parts.reach`; a change when it was)."""
    leg = parts.leg
    pelvis = person["pelvis"]
    down = opts.height_down * leg
    legs = not opts.kinematic and parts.reach is not None and parts.reach.drop < down
    if legs:
        down = parts.reach.drop
    rise = _resample(person.t, pelvis[:, 2] - pelvis[0, 2], t)
    dz = np.clip(rise, -down, opts.height_up * leg)
    if float(np.max(np.abs(rise - dz), initial=0.0)) > 1e-9:
        why = (f" (the legs' reach with both soles down: {1e3 * down:.0f} mm within "
               f"{100 * parts.reach.share:.0f} % of their ranges, less than "
               f"{opts.height_down:g} leg lengths)" if legs else "")
        changes.append(Change(float(t[0]), float(t[-1]), "pelvis height",
                              f"held within {-down * 1e3:.0f} to "
                              f"+{opts.height_up * leg * 1e3:.0f} mm of the start height{why}"))
    return dz


def _balance(parts: Parts, feet_t: dict[str, FootPath], down: dict, t: np.ndarray,
             pc: np.ndarray, opts: Options, dz: np.ndarray, changes: list[Change]
             ) -> tuple[np.ndarray, ...]:
    """The CoM (xy), the ZMP, its reference, its margin and the capture point's in the true
    support polygons: the person's CoM as it was (kinematic), else planned over the shrunk
    support (where both feet are down, within the legs' reach: `_reach_box`)."""
    com0 = parts.com
    lag = opts.lag * np.sqrt(float(com0[2]) / GRAVITY)
    polys = [_support(parts, feet_t, down, k, (lag, opts.lead), t) for k in range(len(t))]
    true_polys = [_support(parts, feet_t, down, k, None, t) for k in range(len(t))]
    if opts.kinematic:
        com_xy, zmp_ref = pc, pc
        zmp = _cart_table_zmp(pc, 1.0 / opts.rate, float(com0[2]))
    else:
        boxes = _reach_box(parts, feet_t, polys, t, dz)
        zmp_ref = np.array([_project(_clip_box(_inner(p, opts.margin), b), x)
                            for p, b, x in zip(polys, boxes, pc, strict=True)])
        _reach_change(parts, polys, boxes, pc, zmp_ref, t, opts, changes)
        zmp_ref = _smooth(zmp_ref, int(round(opts.smooth * opts.rate)))
        com_xy, zmp = plan_com(zmp_ref, 1.0 / opts.rate, float(com0[2]), com0[:2])
    margin = np.array([signed_margin(p, z) for p, z in zip(true_polys, zmp, strict=True)])
    xi = capture_point(com_xy, 1.0 / opts.rate, float(com0[2]))
    capture = np.array([signed_margin(p, x) for p, x in zip(true_polys, xi, strict=True)])
    return com_xy, zmp, zmp_ref, margin, capture


def _inner(poly: np.ndarray, margin: float, keep: float = 0.004) -> np.ndarray:
    """The polygon shrunk by `margin`; a polygon too narrow for that (one sole of a narrow
    foot) by `keep` less than the most that leaves it an area instead (`shrink` keeps an area
    up to its centroid's distance from the nearest edge): a strip along its middle, not its
    centroid (a narrow sole's centroid can be far ahead of the ankle, where the CoM cannot
    go)."""
    out = shrink(poly, margin)
    if len(out) >= 3 and polygon_area(out) > 1e-10:
        return out
    return shrink(poly, max(0.0, signed_margin(poly, np.mean(poly, axis=0)) - keep))


def _reach_box(parts: Parts, feet: dict[str, FootPath], polys: list[np.ndarray],
               t: np.ndarray, dz: np.ndarray) -> list[np.ndarray | None]:
    """Per sample, where the CoM can go (least x, most x, least y, most y; world) when the
    support is both soles (`Parts.reach` at that sample's pelvis drop, moved with the feet's
    midpoint), else None."""
    reach = parts.reach
    if reach is None:
        return [None] * len(t)
    mid0 = 0.5 * sum(parts.sole(s).translation[:2] for s in SIDES)
    box = reach.box(np.maximum(-dz, 0.0))
    out: list[np.ndarray | None] = []
    for k in range(len(t)):
        if not _both_in(polys[k], parts, feet, k):
            out.append(None)
            continue
        centre = parts.com[:2] + 0.5 * (feet["left"].xyz[k, :2] + feet["right"].xyz[k, :2]) - mid0
        out.append(np.array([centre[0] + box[k, 0], centre[0] + box[k, 1],
                             centre[1] + box[k, 2], centre[1] + box[k, 3]]))
    return out


def _both_in(poly: np.ndarray, parts: Parts, feet: dict[str, FootPath], k: int) -> bool:
    """Whether a support polygon holds both soles (each sole's centre inside it)."""
    for side in SIDES:
        centre = feet[side].xyz[k, :2] + np.mean(parts.feet[side].polygon, axis=0)
        if signed_margin(poly, centre) < 0:
            return False
    return True


def _clip_box(poly: np.ndarray, box: np.ndarray | None) -> np.ndarray:
    """A convex polygon cut to a box (least x, most x, least y, most y); the polygon itself
    when there is no box or nothing of it is inside."""
    if box is None or len(poly) < 3:
        return poly
    box = np.array(box, dtype=float)
    for lo, hi in ((0, 1), (2, 3)):  # a box of no width (a robot that cannot sway that way
        # with both soles down): a 2 mm one about its middle, so the cut keeps an area
        mid, half = 0.5 * (box[lo] + box[hi]), max(0.5 * (box[hi] - box[lo]), 1e-3)
        box[lo], box[hi] = mid - half, mid + half
    pts = np.asarray(poly, dtype=float)
    for axis, bound, sign in ((0, box[0], 1.0), (0, box[1], -1.0), (1, box[2], 1.0),
                              (1, box[3], -1.0)):
        kept = []
        for a, b in zip(pts, np.roll(pts, -1, axis=0), strict=True):
            da, db = sign * (a[axis] - bound), sign * (b[axis] - bound)
            if da >= 0:
                kept.append(a)
            if da * db < 0:
                kept.append(a + da / (da - db) * (b - a))
        if len(kept) < 3:
            return poly
        pts = np.array(kept)
    return pts if polygon_area(pts) > 1e-10 else poly


def _reach_change(parts: Parts, polys: list[np.ndarray], boxes: list[np.ndarray | None],
                  pc: np.ndarray, zmp_ref: np.ndarray, t: np.ndarray, opts: Options,
                  changes: list[Change]) -> None:
    """A change when the legs' reach (`boxes`) moved the ZMP reference (`zmp_ref`, before
    smoothing) more than 1 mm from the person's CoM projected into the shrunk support."""
    moved = np.array([b is not None and float(np.linalg.norm(
        z - _project(shrink(p, opts.margin), x))) > 1e-3
        for p, b, x, z in zip(polys, boxes, pc, zmp_ref, strict=True)])
    if not moved.any() or parts.reach is None:
        return
    k = np.flatnonzero(moved)
    b = parts.reach.com_box[0]
    changes.append(Change(float(t[k[0]]), float(t[k[-1]]), "CoM reach",
                          f"with both feet down the CoM kept where the legs reach within "
                          f"{100 * parts.reach.share:.0f} % of their ranges ({1e3 * b[0]:.0f} "
                          f"to +{1e3 * b[1]:.0f} mm forward, {1e3 * b[2]:.0f} to "
                          f"+{1e3 * b[3]:.0f} mm sideways standing; less lower): "
                          f"{len(k) / opts.rate:.1f} s of the person's sway held in"))


def _hands(person: Person, parts: Parts, t: np.ndarray) -> dict[str, np.ndarray]:
    """Each hand's path relative to the pelvis, from its start."""
    hands = {}
    for side in SIDES:
        if side in parts.hands and f"{side}_wrist" in person.parts:
            rel = person[f"{side}_wrist"] - person["pelvis"]
            hands[side] = _resample(person.t, rel - rel[0], t)
    return hands


def _turns(person: Person, parts: Parts, feet_t: dict[str, FootPath], t: np.ndarray,
           opts: Options, changes: list[Change]) -> tuple[np.ndarray, np.ndarray | None]:
    """The pelvis's roll, pitch, yaw (tilt and twist bounded; a change when they were) and the
    head's (None without a head). The twist is also kept within the base's turn with both soles
    down (`LegReach.yaw`), everywhere: a robot whose legs cannot turn its pelvis with both feet
    down (no ankle roll) keeps it with them."""
    pelvis_rpy = _resample(person.t, _rpy(person.turns["pelvis"]), t)
    feet_yaw = 0.5 * (feet_t["left"].yaw + feet_t["right"].yaw) - 0.5 * (
        feet_t["left"].yaw[0] + feet_t["right"].yaw[0])
    less, more = -opts.twist, opts.twist
    legs = parts.reach is not None and min(-parts.reach.yaw[0], parts.reach.yaw[1]) < opts.twist
    if legs:
        less, more = max(less, parts.reach.yaw[0]), min(more, parts.reach.yaw[1])
    lo, hi = feet_yaw + less, feet_yaw + more
    if parts.yaw_range is not None:  # each foot's yaw against the pelvis within its hip's range
        for side in SIDES:
            turned = feet_t[side].yaw - feet_t[side].yaw[0]
            a, b = parts.yaw_range[side]
            lo = np.maximum(lo, turned - opts.hip_turn * b)
            hi = np.minimum(hi, turned - opts.hip_turn * a)
        mid = 0.5 * (lo + hi)
        lo, hi = np.minimum(lo, mid), np.maximum(hi, mid)  # none fits every bound: halfway
    limited = np.column_stack([np.clip(pelvis_rpy[:, 0], -opts.tilt, opts.tilt),
                               np.clip(pelvis_rpy[:, 1], -opts.tilt, opts.tilt),
                               np.clip(pelvis_rpy[:, 2], lo, hi)])
    if np.max(np.abs(limited - pelvis_rpy)) > 0.05:
        k = np.flatnonzero(np.max(np.abs(limited - pelvis_rpy), axis=1) > 0.05)
        changes.append(Change(float(t[k[0]]), float(t[k[-1]]), "pelvis turn",
                              f"the pelvis turned up to {np.max(np.abs(pelvis_rpy[:, 2])):.2f} "
                              f"rad: held within {less:+.2f} to {more:+.2f} rad of the feet"
                              + (" (the legs' reach with both soles down)" if legs else "")
                              + f" and the hips' yaw ranges, tilt within ±{opts.tilt:g} rad"))
    pelvis_rpy = limited
    head_rpy = None
    if parts.head is not None and "head" in person.turns:
        head_rpy = np.clip(_resample(person.t, _rpy(person.turns["head"]), t) - pelvis_rpy,
                           -opts.head_tilt, opts.head_tilt) + pelvis_rpy
    return pelvis_rpy, head_rpy


def make_plan(clip: Clip, m: SkeletonMap, parts: Parts, opts: Options) -> Plan:
    """The plan of a clip segment on the robot: feet, CoM and ZMP, hands, turns, and every
    change made to what the person did."""
    person, schedule, changes = _person(clip, m, parts, opts)
    leg = parts.leg
    travel, spread = _travel(person, leg * opts.step)
    start = {s: parts.sole(s).translation[:2].copy() for s in SIDES}
    start_yaw = {s: float(pin.rpy.matrixToRpy(parts.sole(s).rotation)[2]) for s in SIDES}
    gap = float(np.linalg.norm(start["left"] - start["right"]))
    half_width = max(float(np.ptp(parts.feet[s].polygon[:, 1])) for s in SIDES) / 2
    min_gap = max(0.9 * gap, 2 * half_width + 0.01)
    feet, travel = _fit_steps(person, schedule, start, start_yaw, (travel, spread), min_gap,
                              leg, opts, changes,
                              None if opts.kinematic else _turn_room(parts, opts))
    t = np.arange(0.0, person.t[-1] + 1e-9, 1.0 / opts.rate)
    feet_t = {s: FootPath(_resample(person.t, feet[s].xyz, t), _resample(person.t,
                                                                           feet[s].yaw, t))
              for s in SIDES}
    down = _late_landings({s: _nearest(person.t, schedule.robot[s], t) for s in SIDES},
                          int(round(opts.land_delay * opts.rate)))
    person_down = {s: _nearest(person.t, schedule.person[s], t) for s in SIDES}
    person_feet = {s: _resample(person.t, person_place(person_foot(person, s)[0], start[s],
                                                      travel), t)
                   for s in SIDES}
    com0 = parts.com
    pc = com0[:2] + travel * _resample(person.t, person.com[:, :2] - person.com[0, :2], t)
    dz = _pelvis_height(person, t, parts, opts, changes)
    com_xy, zmp, zmp_ref, margin, capture = _balance(parts, feet_t, down, t, pc, opts, dz,
                                                     changes)
    com = np.column_stack([com_xy, com0[2] + dz])
    hands = _hands(person, parts, t)
    pelvis_rpy, head_rpy = _turns(person, parts, feet_t, t, opts, changes)
    plan = Plan(t, feet_t, down, person_down, person_feet, com, zmp, zmp_ref, pc, margin,
                capture, hands, pelvis_rpy, head_rpy, travel, person.scale, changes)
    plan.events = _events(t, down)
    if person.clip_t is not None:  # (held through the lead-in, the pauses and the lead-out)
        plan.clip_t = np.interp(t, person.t, person.clip_t)
    return plan


def _travel(person: Person, step_max: float) -> tuple[float, str | None]:
    """The horizontal scale that keeps the feet within `step_max` of each other, and why it
    is below 1 (None: it is 1)."""
    dl = person["left_ankle"][:, :2] - person["left_ankle"][0, :2]
    dr = person["right_ankle"][:, :2] - person["right_ankle"][0, :2]
    spread = float(np.max(np.linalg.norm(dl - dr, axis=1)))
    if spread <= step_max:
        return 1.0, None
    return step_max / spread, (f"the feet came {1e3 * spread:.0f} mm apart (scaled by leg "
                               f"length), more than the robot's {1e3 * step_max:.0f} mm")


def _fit_steps(person: Person, schedule: Schedule, start: dict[str, np.ndarray],
               start_yaw: dict[str, float], spread: tuple[float, str | None], min_gap: float,
               leg: float, opts: Options, changes: list[Change],
               turn_room: dict[str, tuple[float, float]] | None = None
               ) -> tuple[dict[str, FootPath], float]:
    """The feet's paths and the horizontal scale: the feet's spread's (`_travel`: the scale
    and why it is below 1), lowered (by tenths, to at most `min_travel` of it) until every
    landing is within `land_error` of where the scaled person's foot landed: a step that lands
    beyond the robot's reach is shortened toward the standing foot, and a person's stance foot
    that slides (which the robot's does not follow) puts the next landing further from it; a
    smaller scale shrinks both (reported)."""
    first, reason = spread
    travel = first
    while True:
        tried: list[Change] = []
        feet = foot_paths(person, schedule, start, start_yaw, travel, opts.clearance * leg,
                          min_gap, tried, max_lift=opts.max_lift * leg,
                          reach=(opts.reach * leg, opts.reach_side * leg),
                          turn_room=turn_room,
                          turn_rate=np.inf if opts.kinematic else opts.turn_rate)
        errors = landing_errors(feet, person, schedule, start, travel)
        worst = float(errors.max()) if len(errors) else 0.0
        if worst <= opts.land_error or \
                travel * 0.9 < opts.min_travel * first - 1e-12:
            break
        travel *= 0.9
    why = f"every horizontal displacement scaled by {travel:.2f}"
    if travel < first:
        why += (f", so the robot's feet land where the scaled person's did (within "
                f"{1e3 * worst:.0f} mm)")
    if reason is not None or travel < first:
        changes.append(Change(float(person.t[0]), float(person.t[-1]), "steps shortened",
                              f"{reason}: {why}" if reason is not None else
                              f"{why} (steps that land beyond the robot's reach or after a "
                              "slide of the person's stance foot)"))
    changes.extend(tried)
    return feet, travel


def _turn_room(parts: Parts, opts: Options) -> dict[str, tuple[float, float]] | None:
    """Per side, the least and most yaw of that foot against the other's (both from their
    start yaws) the two hips' yaw ranges allow within `hip_turn` of them (the pelvis between
    them), None when no range bounds them."""
    if parts.yaw_range is None:
        return None
    out = {}
    for side in SIDES:
        other = "right" if side == "left" else "left"
        lo_s, hi_s = parts.yaw_range[side]
        lo_o, hi_o = parts.yaw_range[other]
        out[side] = (opts.hip_turn * (lo_s - hi_o), opts.hip_turn * (hi_s - lo_o))
    return out


def _support(parts: Parts, feet: dict[str, FootPath], down: dict[str, np.ndarray], k: int,
             window: tuple[float, float] | None, t: np.ndarray) -> np.ndarray:
    """Support polygon at sample k: soles of the feet down (with `window` (lag, lead): down
    over the whole window from lag s before to lead s after, so the ZMP is on the stance foot
    early and moves onto a landed foot late)."""
    pts = []
    for side in SIDES:
        if window is None:
            ok = bool(down[side][k])
        else:
            lo = int(np.searchsorted(t, t[k] - window[0]))
            hi = int(np.searchsorted(t, t[k] + window[1], side="right"))
            ok = bool(down[side][lo:hi].all())
        if ok:
            c, s = np.cos(feet[side].yaw[k]), np.sin(feet[side].yaw[k])
            rot = np.array([[c, -s], [s, c]])
            pts.append(parts.feet[side].polygon @ rot.T + feet[side].xyz[k, :2])
    if not pts and window is not None:  # both feet changing within the window: those down now
        return _support(parts, feet, down, k, None, t)
    if not pts:
        raise ValueError(f"no foot down at {t[k]:.3f} s")
    return convex_hull(np.vstack(pts))


def _project(poly: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The point of a convex polygon nearest `p` (a polygon shrunk to nothing: its centroid)."""
    if len(poly) == 1 or polygon_area(poly) < 1e-10:
        return np.mean(poly, axis=0)
    if len(poly) >= 3 and signed_margin(poly, p) >= 0:
        return np.asarray(p, dtype=float).copy()
    best, best_d = None, np.inf
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        ab = b - a
        s = float(np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0))
        q = a + s * ab
        d = float(np.linalg.norm(p - q))
        if d < best_d:
            best, best_d = q, d
    return best


def capture_point(com: np.ndarray, dt: float, z_c: float) -> np.ndarray:
    """The capture point c + ċ/ω (ω = sqrt(g / z_c)) of a CoM path (T × 2) sampled every `dt` s."""
    return com + np.gradient(com, dt, axis=0) / np.sqrt(GRAVITY / z_c)


def _cart_table_zmp(com: np.ndarray, dt: float, z_c: float) -> np.ndarray:
    acc = np.gradient(np.gradient(com, dt, axis=0), dt, axis=0)
    return com - z_c / GRAVITY * acc


def _dwell(person: Person, schedule: Schedule, dwell: float, changes: list[Change]
           ) -> tuple[Person, Schedule]:
    """Time to shift the weight: before every lift-off out of double support, both feet stay
    down at least `dwell` s (the clip's frame before the lift-off held). The per-tick solver
    keeps the CoM over the support polygon, so a foot can only lift once the CoM is over the
    other; a person's 0.1 s of double support is far too short for that."""
    t = person.t
    dt = float(t[1] - t[0])
    need = int(round(dwell / dt))
    both = schedule.robot["left"] & schedule.robot["right"]
    index: list[int] = []
    run = 0
    added, pauses = 0, 0
    for k in range(len(t)):
        lifting = k > 0 and both[k - 1] and not both[k]
        if lifting and run < need:
            index += [k - 1] * (need - run)
            added += need - run
            pauses += 1
        run = run + 1 if both[k] else 0
        index.append(k)
    if not added:
        return person, schedule
    return _retimed(person, schedule, index, changes, Change(
        0.0, 0.0, "weight shift time", f"{pauses} lift-offs waited for the CoM: both feet down "
        f"at least {dwell:g} s before each ({added * dt:.1f} s added)"))


def _retimed(person: Person, schedule: Schedule, index: list[int], changes: list[Change],
             change: Change) -> tuple[Person, Schedule]:
    """The person and the schedule at the clip frames `index` (some repeated), and the earlier
    changes' times moved onto the new time line (`change` appended)."""
    dt = float(person.t[1] - person.t[0])
    idx = np.array(index)
    new_t = np.arange(len(idx)) * dt
    p = Person(new_t, {r: v[idx] for r, v in person.parts.items()}, person.scale, person.leg,
               person.com[idx], {r: v[idx] for r, v in person.turns.items()},
               person.mirrored, person.speed,
               None if person.clip_t is None else person.clip_t[idx])
    s = Schedule(new_t, {k: v[idx] for k, v in schedule.person.items()},
                 {k: v[idx] for k, v in schedule.robot.items()}, [])
    for c in changes:  # the earlier changes' times, in the new time line
        c.t0 = float(np.searchsorted(idx, int(round(c.t0 / dt))) * dt)
        c.t1 = float(np.searchsorted(idx, int(round(c.t1 / dt))) * dt)
    change.t1 = float(new_t[-1])
    changes.append(change)
    return p, s


def _slow_swings(person: Person, schedule: Schedule, min_swing: float, changes: list[Change]
                 ) -> tuple[Person, Schedule]:
    """Every swing (one foot up) shorter than `min_swing` s slowed to it: its frames spread
    over the longer time (some shown twice). A swing the robot's solver must follow faster than
    its legs can accelerate lags its track and lands late, in the air."""
    t = person.t
    dt = float(t[1] - t[0])
    need = int(round(min_swing / dt))
    if len(t) < 2 or need < 2:
        return person, schedule
    one_up = schedule.robot["left"] != schedule.robot["right"]
    index: list[int] = []
    slowed, added = 0, 0
    edges = np.flatnonzero(one_up[1:] != one_up[:-1]) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(t)]])
    for a, b in zip(starts, ends, strict=True):
        n = int(b - a)
        if one_up[a] and a > 0 and b < len(t) and n < need:
            index += np.floor(np.linspace(a, b, need, endpoint=False)).astype(int).tolist()
            slowed += 1
            added += need - n
        else:
            index += list(range(int(a), int(b)))
    if not slowed:
        return person, schedule
    return _retimed(person, schedule, index, changes, Change(
        0.0, 0.0, "swings slowed", f"{slowed} swing{'s' if slowed > 1 else ''} shorter than "
        f"{min_swing:.2f} s slowed to it ({added * dt:.1f} s added)"))


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    """A centred moving average over `n` samples (ends held), so the ZMP reference moves from
    foot to foot in a ramp instead of a jump."""
    if n < 2:
        return x
    pad = np.concatenate([np.repeat(x[:1], n, axis=0), x, np.repeat(x[-1:], n, axis=0)])
    kernel = np.ones(n) / n
    out = np.column_stack([np.convolve(pad[:, k], kernel, mode="same") for k in range(x.shape[1])])
    return out[n:-n]


def _late_landings(down: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """Each contact made `n` samples after the foot's path is back on the floor (at rest there),
    so the contact holds it where it stands, not a few mm above; never later than the other
    foot's lift-off (one foot is always down)."""
    out = {s: d.copy() for s, d in down.items()}
    for side in SIDES:
        d, other = down[side], down["right" if side == "left" else "left"]
        for k in np.flatnonzero(~d[:-1] & d[1:]) + 1:
            stop = min(len(d), k + n)
            j = k
            while j < stop and other[j]:
                out[side][j] = False
                j += 1
    return out


def _events(t: np.ndarray, down: dict[str, np.ndarray]) -> list[tuple[float, str, bool]]:
    out = []
    for side in SIDES:
        d = down[side]
        for k in np.flatnonzero(d[1:] != d[:-1]) + 1:
            out.append((float(t[k]), side, bool(d[k])))
    return sorted(out)
