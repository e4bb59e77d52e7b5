"""The robot's foot paths from the person's, over the robot's contact schedule.

While a foot is down it is held where it landed (sole flat, z = 0). A swing goes from where the
foot stood to where the person's foot landed (its xy and yaw), along a quintic smootherstep, and
rises by the person's lift over the straight line between lift-off and landing, at least
`clearance` and at most `max_lift`, along the bump 64 s³ (1 − s)³: no speed and no acceleration
at either end, in every coordinate, so the solver's foot can follow it and touches down softly
(a foot that is asked to start or stop abruptly lags its track and lands late, in the air). In
the first and last `lift` of the swing the foot only rises and lowers. A swing turns the foot
at most `turn_rate` rad per second of swing on average (a person's foot twists at up to 7 rad/s,
beyond a hip yaw servo's no-load speed, and the standing foot must hold the reaction about the
vertical by friction alone); the turn it leaves out is given up, reported. The feet never come
closer sideways than `min_gap` (their width at the start pose): a crossing step is widened,
reported. Each landing beside a standing foot is then fitted to that foot as the robot holds it
(the person's may have slid away meanwhile): within reach of its place beside it, `min_gap`
clear of it sideways, and turned against it no further than the hips' yaw ranges allow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robotd.retarget.contacts import FLAT_PERCENTILE, Change, Schedule
from robotd.retarget.person import Person

SIDES = ("left", "right")


@dataclass
class FootPath:
    """Per frame: sole position (x, y, z) and yaw in the robot's world frame."""

    xyz: np.ndarray
    yaw: np.ndarray


def person_foot(person: Person, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint of heel and toe (xy), the lowest of their rises (z), and the foot's yaw."""
    heel, toe = person[f"{side}_ankle"], person[f"{side}_toe"]
    mid = 0.5 * (heel[:, :2] + toe[:, :2])
    rise = np.minimum(heel[:, 2] - np.percentile(heel[:, 2], FLAT_PERCENTILE),
                      toe[:, 2] - np.percentile(toe[:, 2], FLAT_PERCENTILE))
    turn = person.turns.get(f"{side}_ankle")
    if turn is None:
        d = toe[:, :2] - heel[:, :2]
        yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    else:  # the ankle's turn about the vertical since the start
        yaw = np.unwrap(np.arctan2(turn[:, 1, 0], turn[:, 0, 0]))
    return mid, rise, yaw


def foot_paths(person: Person, schedule: Schedule, start: dict[str, np.ndarray],
               start_yaw: dict[str, float], travel: float, clearance: float,
               min_gap: float, changes: list[Change], max_yaw: float = 0.6,
               max_lift: float = np.inf, lift: float = 0.15, turn_rate: float = np.inf,
               reach: tuple[float, float] = (np.inf, np.inf),
               turn_room: dict[str, tuple[float, float]] | None = None
               ) -> dict[str, FootPath]:
    """`start[side]`: the robot sole's xy at the start pose; `travel` scales the person's
    horizontal displacements (1: as scaled by leg length); foot yaw within ±`max_yaw` of the
    start; `lift`: the share of the swing at each end in which the foot only rises (lowers);
    `turn_rate` (rad/s): a swing's largest mean turn rate; `reach` (forward, sideways): the
    farthest a foot lands beside the standing foot (from the start pose's offset, turned with
    it), along and across its heading (an ellipse): a step further is shortened toward it;
    `turn_room[side]` (least, most): that foot's yaw against the standing foot's, both from
    their start yaws, at a landing (the hips' yaw ranges): a turn beyond is given up."""
    t = person.t
    targets, yaws, rises = {}, {}, {}
    for side in SIDES:
        mid, rise, yaw = person_foot(person, side)
        targets[side] = person_place(mid, start[side], travel)
        yaws[side] = start_yaw[side] + np.clip(yaw - yaw[0], -max_yaw, max_yaw)
        rises[side] = rise
    heading = 0.5 * (yaws["left"] + yaws["right"])  # the robot's feet's (bounded) heading
    _keep_apart(t, targets, heading, min_gap, changes)

    turned: dict[str, dict[float, float]] = {}  # side → {landing time: turn given up}

    def path(side: str) -> FootPath:
        return _side_path(t, schedule.phases(side), targets[side], yaws[side], rises[side],
                          start[side], start_yaw[side], clearance, max_lift, lift, turn_rate,
                          turned.setdefault(side, {}))

    out = {side: path(side) for side in SIDES}
    _fit_landings(t, schedule, out, targets, yaws, start, start_yaw, path, reach, min_gap,
                  turn_room, changes)
    _report_turns(sorted(x for side in SIDES for x in turned[side].items()), turn_rate, changes)
    return out


@dataclass
class _Fitted:
    """What the landings beside a standing foot gave up: (time, by how much) per rule."""

    shortened: list[tuple[float, float]]
    narrowed: list[tuple[float, float]]
    twisted: list[tuple[float, float]]


def _fit_landings(t: np.ndarray, schedule: Schedule, out: dict[str, FootPath],
                  targets: dict[str, np.ndarray], yaws: dict[str, np.ndarray],
                  start: dict[str, np.ndarray], start_yaw: dict[str, float],
                  path: Callable[[str], FootPath], reach: tuple[float, float], min_gap: float,
                  turn_room: dict[str, tuple[float, float]] | None,
                  changes: list[Change]) -> None:
    """Each landing beside a standing foot, against where that foot stands (held where it
    landed, which the person's may have slid away from): within `reach` of its place beside it,
    at least `min_gap` from it sideways (across the two feet's mean heading, as `_keep_apart`
    measures it) and turned against it within `turn_room`; `out[side]` made again by `path`
    where a landing moved (reported)."""
    fitted = _Fitted([], [], [])
    landings = sorted((a, side) for side in SIDES for a, _, down in schedule.phases(side)
                      if down and a > 0)
    for k, side in landings:
        other = "right" if side == "left" else "left"
        if not schedule.robot[other][k]:
            continue
        stand, heading = out[other].xyz[k, :2], float(out[other].yaw[k])
        turn = heading - start_yaw[other]
        c, s_ = np.cos(turn), np.sin(turn)
        offset = np.array([[c, -s_], [s_, c]]) @ (start[side] - start[other])
        moved = _within_reach(targets[side], k, stand, offset, heading, reach, t, fitted)
        mean = 0.5 * (heading + yaws[side][k])
        outward = np.array([-np.sin(mean), np.cos(mean)]) * (1.0 if side == "left" else -1.0)
        short = min_gap - float(np.dot(targets[side][k] - stand, outward))
        if short > 0.0:
            targets[side][k] = targets[side][k] + short * outward
            fitted.narrowed.append((float(t[k]), short))
            moved = True
        if turn_room is not None:
            rel = yaws[side][k] - start_yaw[side] - turn
            kept = float(np.clip(rel, *turn_room[side]))
            if abs(rel - kept) > 1e-9:
                yaws[side][k] += kept - rel
                fitted.twisted.append((float(t[k]), abs(rel - kept)))
                moved = True
        if moved:
            out[side] = path(side)
    _report_landings(fitted, reach, min_gap, changes)


def _within_reach(target: np.ndarray, k: int, stand: np.ndarray, offset: np.ndarray,
                  heading: float, reach: tuple[float, float], t: np.ndarray,
                  fitted: _Fitted) -> bool:
    """A landing beyond the ellipse `reach` (along, across the standing foot's heading) about
    its place beside the standing foot (`stand` + `offset`) moved onto it; whether it moved."""
    d = target[k] - stand - offset
    along = np.cos(heading) * d[0] + np.sin(heading) * d[1]
    across = -np.sin(heading) * d[0] + np.cos(heading) * d[1]
    far = float(np.hypot(along / reach[0], across / reach[1]))
    if far <= 1.0:
        return False
    target[k] = stand + offset + d / far
    fitted.shortened.append((float(t[k]), float(np.linalg.norm(d))))
    return True


def _report_landings(fitted: _Fitted, reach: tuple[float, float], min_gap: float,
                     changes: list[Change]) -> None:
    """One change per rule that moved a landing: its span, how many, the most it moved."""
    rules = (
        (fitted.shortened, "steps clamped", lambda most: (
            "landed beyond the robot's reach from the place beside the standing foot (an "
            f"ellipse {1e3 * reach[0]:.0f} mm along the standing foot, {1e3 * reach[1]:.0f} mm "
            f"across; up to {1e3 * most:.0f} mm from that place): shortened to it")),
        (fitted.narrowed, "feet apart", lambda most: (
            "landed closer sideways to the standing foot (held where it landed) than the "
            f"robot's soles allow ({1e3 * min_gap:.0f} mm; up to {1e3 * most:.0f} mm closer): "
            "moved out")),
        (fitted.twisted, "steps turned less", lambda most: (
            "turned the foot against the standing foot further than the hips' yaw ranges "
            f"allow (up to {most:.2f} rad beyond): landed turned as far as they allow")))
    for moved, what, text in rules:
        if moved:
            n = len(moved)
            changes.append(Change(moved[0][0], moved[-1][0], what,
                                  f"{n} step{'s' if n > 1 else ''} "
                                  + text(max(f for _, f in moved))))


def _report_turns(slowed: list[tuple[float, float]], turn_rate: float,
                  changes: list[Change]) -> None:
    """The "swing turns" change of the swings whose turn was bounded, (landing time, rad
    given up) each, if any."""
    if not slowed:
        return
    n = len(slowed)
    changes.append(Change(slowed[0][0], slowed[-1][0], "swing turns",
                          f"{n} swing{'s' if n > 1 else ''} turned the foot faster than "
                          f"{turn_rate:g} rad/s on average: turned at that rate (up to "
                          f"{max(g for _, g in slowed):.2f} rad less than the person's foot)"))


def landing_errors(paths: dict[str, FootPath], person: Person, schedule: Schedule,
                   start: dict[str, np.ndarray], travel: float) -> np.ndarray:
    """How far each landing of `paths` is from where the scaled person's foot landed (m), in
    the order of the schedule's landings (empty without a step)."""
    out = []
    for side in SIDES:
        place = person_place(person_foot(person, side)[0], start[side], travel)
        for a, _, down in schedule.phases(side):
            if down and a > 0:
                out.append(float(np.linalg.norm(paths[side].xyz[a, :2] - place[a])))
    return np.array(out)


def person_place(mid: np.ndarray, start: np.ndarray, travel: float) -> np.ndarray:
    """Where the scaled person's foot is (frames × 2), from its path `mid` (`person_foot`):
    the robot's start place plus the person's horizontal displacement scaled by `travel`."""
    return start + travel * (mid - mid[0])


def _side_path(t: np.ndarray, phases: list[tuple[int, int, bool]], target: np.ndarray,
               tyaw: np.ndarray, rise: np.ndarray, start: np.ndarray, start_yaw: float,
               clearance: float, max_lift: float, lift: float, turn_rate: float,
               turned: dict[float, float]) -> FootPath:
    """One foot's path over its phases (see the module's docstring); each swing whose turn
    was bounded by `turn_rate` in `turned` as {landing time: rad given up}."""
    xy = np.empty_like(target)
    z = np.zeros(len(t))
    psi = np.empty(len(t))
    shift, shift_yaw = np.zeros(2), 0.0
    for a, b, down in phases:
        if down:
            held = target[a] + shift if a > 0 else start
            held_yaw = tyaw[a] + shift_yaw if a > 0 else start_yaw
            xy[a:b] = held
            psi[a:b] = held_yaw
            if b < len(t):  # the shift carried into the next swing
                shift = held - target[b]
                shift_yaw = held_yaw - tyaw[b]
        else:
            n = b - a
            s = np.linspace(0.0, 1.0, n + 2)[1:-1]
            if b < len(t):  # a step: from where it stood to where the person's foot landed
                goal, goal_yaw = target[b], tyaw[b]
            else:  # the segment ends mid-swing: the person's path, from where it stood
                goal, goal_yaw = target[b - 1] + shift, tyaw[b - 1] + shift_yaw
            start_xy = xy[a - 1] if a > 0 else start
            start_psi = psi[a - 1] if a > 0 else start_yaw
            if b < len(t) and np.isfinite(turn_rate):  # (a step: the held yaw carries on)
                span = turn_rate * float(t[b] - t[max(a - 1, 0)])
                wanted = goal_yaw - start_psi
                if abs(wanted) > span:
                    goal_yaw = start_psi + float(np.copysign(span, wanted))
                    turned[float(t[b])] = abs(wanted) - span
            move = _smootherstep(np.clip((s - lift) / max(1.0 - 2 * lift, 1e-9), 0.0, 1.0))
            xy[a:b] = start_xy + (goal - start_xy) * move[:, None]
            psi[a:b] = start_psi + (goal_yaw - start_psi) * move
            shift = np.zeros(2)
            shift_yaw = goal_yaw - tyaw[b] if b < len(t) else 0.0  # (a bounded turn)
            r0 = rise[a - 1] if a > 0 else 0.0
            r1 = rise[b] if b < len(t) else rise[b - 1]
            peak = float(np.max(rise[a:b] - (r0 + (r1 - r0) * s)))
            height = min(max(peak, clearance), max_lift)
            z[a:b] = height * _bump(s)
    return FootPath(np.column_stack([xy, z]), psi)


def _smootherstep(s: np.ndarray) -> np.ndarray:
    """0 → 1 with no speed and no acceleration at either end (the quintic 6s⁵ − 15s⁴ + 10s³)."""
    return s * s * s * (s * (6.0 * s - 15.0) + 10.0)


def _bump(s: np.ndarray) -> np.ndarray:
    """0 → 1 (at s = ½) → 0 with no speed and no acceleration at either end: 64 s³ (1 − s)³."""
    return 64.0 * (s * (1.0 - s)) ** 3


def pin_yaw(r: np.ndarray) -> float:
    return float(np.arctan2(r[1, 0], r[0, 0]))


def _keep_apart(t: np.ndarray, targets: dict[str, np.ndarray], heading: np.ndarray,
                min_gap: float, changes: list[Change]) -> None:
    """Where the person's feet come closer sideways (across the feet's mean heading) than
    `min_gap`, both are moved apart symmetrically (a crossing step becomes a narrow one)."""
    side_axis = np.column_stack([-np.sin(heading), np.cos(heading)])  # the person's left
    gap = np.einsum("ka,ka->k", targets["left"] - targets["right"], side_axis)
    short = gap < min_gap
    if not short.any():
        return
    push = 0.5 * np.where(short, min_gap - gap, 0.0)[:, None] * side_axis
    targets["left"] += push
    targets["right"] -= push
    k = np.flatnonzero(short)
    changes.append(Change(float(t[k[0]]), float(t[k[-1]]), "feet apart",
                          f"the feet came {1e3 * float(min_gap - gap.min()):.0f} mm closer "
                          f"sideways than the robot's soles allow ({1e3 * min_gap:.0f} mm): "
                          "kept apart"))
