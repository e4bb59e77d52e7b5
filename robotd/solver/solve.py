"""The consistency solver, one tick: strict rows exactly (eqs. 1–3), tracks by SR-inverse in their
null space (4–7), a posture level beneath, joint-range rows, the consistency check (8) and, when it
fails, the rigid-body correction of section 3 with the capture-point margin of METHOD.md, and
when the correction is rejected, a fallback in which the tracks give way (never the motion that
failed).

`solve` is a pure function of (workspace, state, tracks, contacts, params): the workspace only
holds Pinocchio scratch buffers for the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from robotd.model.robot import Robot
from robotd.solver.consistency import Check, HullCache, admissible_wrench, check
from robotd.solver.kinematics import Kinematics
from robotd.solver.levels import best_effort_level, stacked_levels, strict_level
from robotd.solver.linalg import DAMP_EPS
from robotd.solver.rows import RowStack
from robotd.solver.tilt import tilt_row
from robotd.solver.tracks.base import Track
from robotd.solver.tracks.contact import ContactTrack

# The three tests of eq. (8) and the yaw friction test; "margin" and "capture" are margins.
_VALIDITY = ("pull", "friction", "zmp", "yaw")
# The correction's base rows are met exactly unless rank deficient: damping them (as kinematic
# rows near a singularity are) would leave the wrench short of admissible, and a correction that
# needs too much is rejected whole instead (see `solve`).
EXACT_EPS = 1e-6


@dataclass(frozen=True)
class SolverParams:
    dt: float  # s, the tick
    nullspace_damping: float = 2.0  # K_D, 1/s
    sr_k0: float = 0.01
    sr_w0: float = 0.001
    consistency: bool = True  # run the check (8) and the correction (section 3)
    capture: bool = True  # also keep the capture point inside with a margin
    capture_margin: float = 0.015  # m
    capture_target: float = 0.030  # m
    capture_gain: float = 1.5
    zmp_margin: float = 0.015  # m: closer to the edge is corrected, to at least this far inside
    ground_z: float = 0.0
    limit_iterations: int = 6
    brake_acceleration: float = 20.0  # rad/s²: joints start braking toward a bound at this rate
    max_acceleration: float = 100.0  # rad/s²: no joint is asked for more
    limit_zone: float = 0.15  # rad before a range bound where a joint's weight falls …
    limit_scale_min: float = 0.1  # … to this
    max_tilt: float | None = 0.26  # rad: the base never leans further from upright (free base)
    # The fallback when a correction is rejected: the share of their drive the choreography's
    # tracks keep in each try, before every track is tried braking (see `_fallback`).
    fallback_scales: tuple[float, ...] = (0.5, 0.0)
    # CoM targets are held inside the support polygon shrunk by zmp_margin + capture_margin
    # (`RowStack.assemble`): a CoM cannot rest where the ZMP cannot be.
    com_in_support: bool = True

    @classmethod
    def from_robot(cls, robot: Robot, rate_hz: float | None = None, **overrides) -> SolverParams:
        c = robot.config.control
        b = c.balance
        values = dict(dt=1.0 / (rate_hz or c.rate_hz), nullspace_damping=c.nullspace_damping,
                      max_acceleration=c.max_acceleration,
                      brake_acceleration=min(c.brake_acceleration, c.max_acceleration),
                      sr_k0=c.sr_k0, sr_w0=c.sr_w0, zmp_margin=b.zmp_margin,
                      capture_margin=b.capture_margin,
                      capture_target=b.capture_target, capture_gain=b.capture_gain,
                      max_tilt=b.max_tilt)
        values.update(overrides)
        return cls(**values)


@dataclass
class State:
    t: float  # s since the choreography started
    q: np.ndarray  # nq, Pinocchio order
    v: np.ndarray  # nv
    # The joint-range rows the last tick ended with, (joint index, +1 upper / −1 lower bound):
    # a warm start. They join the first solve at this tick's bounds, and each one the solve
    # does not need (its dual says the joint would move inward) is dropped again.
    active: tuple[tuple[int, int], ...] = ()


@dataclass
class Solution:
    a: np.ndarray  # θ̈, nv
    wrench: np.ndarray  # (f, n) the environment supplies: world frame, about the world origin
    zmp: np.ndarray  # (2,) of `wrench`
    polygon: np.ndarray  # K×2 support polygon of the active contacts (world xy)
    valid: bool  # final wrench passes every check
    failed: list[str]  # checks the uncorrected motion failed (pull, friction, zmp, yaw, margin,
    # capture)
    corrected: bool  # the correction ran
    zmp_margin: float  # m inside the polygon (negative outside), final
    capture_point: np.ndarray
    capture_margin: float
    track_errors: dict[str, float]  # |r_d − r| per track and contact (m or rad)
    damping: float  # SR-inverse k used on the track level
    manipulability: float  # w of the track level
    high_rank: int  # numerical rank of the strict rows
    limited: list[str] = field(default_factory=list)  # joints held at a range bound this tick,
    # and "base_tilt" when the base was held at its tilt limit
    active: tuple[tuple[int, int], ...] = ()  # the joint-range rows, for the next tick's State
    # (only those of the θ̈ returned: nothing of a rejected or discarded try)
    track_scale: float = 1.0  # share of their drive the tracks in `gave_way` kept: 1 normally,
    # less when the fallback ran (the correction was rejected) and they gave way this tick
    gave_way: tuple[str, ...] = ()  # the tracks that gave way this tick: CoM tracks whose
    # target was held inside the support, and the tracks the fallback scaled back


class Workspace:
    """Scratch buffers for one robot (Pinocchio data, index arrays, constants of the joint box)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.model
        self.kin = Kinematics(robot.model)
        self.dyn = robot.model.createData()
        self.nv = robot.model.nv
        self.free = not robot.fixed_base
        self.mass = robot.mass
        self.idx_q = np.array([j.idx_q for j in robot.joints], dtype=int)
        self.idx_v = np.array([j.idx_v for j in robot.joints], dtype=int)
        self.lower = np.array([j.lower for j in robot.joints])
        self.upper = np.array([j.upper for j in robot.joints])
        self.names = [j.name for j in robot.joints]
        self.zero_v = np.zeros(self.nv)
        self.ones_v = np.ones(self.nv)
        self.ones_v.flags.writeable = False
        n = len(self.idx_q)
        # Both bounds of every joint at once: distance sign · (bound − q) for [upper; lower].
        self.idx_q2 = np.concatenate([self.idx_q, self.idx_q])
        self.idx_v2 = np.concatenate([self.idx_v, self.idx_v])
        self.bound2 = np.concatenate([self.upper, self.lower])
        self.sign2 = np.concatenate([np.ones(n), -np.ones(n)])
        vmax = np.array([j.max_velocity for j in robot.joints])
        self.vmax2 = np.concatenate([vmax, vmax])
        self.eye_rows = np.eye(self.nv)[self.idx_v]  # row i: θ̈ of joint i
        self.hull = HullCache()
        self._stacks: dict[tuple, RowStack] = {}
        self._zone: tuple[float, np.ndarray] | None = None

    def stack(self, contacts: Sequence[ContactTrack], tracks: Sequence[Track]) -> RowStack:
        """The row stack of these contacts and tracks, made on first use. Keyed by identity (the
        stack holds the tracks, so the identities stay unique while it is cached) and checked
        against what shapes it (priority, weight, gains, rows), so a changed track is restacked."""
        key = (tuple(map(id, contacts)), tuple(map(id, tracks)))
        stack = self._stacks.get(key)
        if stack is None or stack.signature != RowStack.signature_of(tracks):
            if len(self._stacks) >= 16:
                self._stacks.clear()
            stack = self._stacks[key] = RowStack(self.nv, contacts, tracks)
        return stack

    def limit_zone(self, zone: float) -> np.ndarray:
        """Per joint, the width of the zone before a bound where its weight falls (at most a
        quarter of its range)."""
        if self._zone is None or self._zone[0] != zone:
            self._zone = (zone, np.minimum(zone, 0.25 * (self.upper - self.lower)))
        return self._zone[1]


def joint_box(ws: Workspace, q: np.ndarray, v: np.ndarray, params: SolverParams
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-joint interval [lo, hi] of θ̈ that keeps each joint inside what it can do, and the
    column scaling of the solve (θ̈ = D x).

    The interval:
    - its velocity next tick stays within what still lets it stop at its range bound braking at
      `brake_acceleration`, counting the tick's own travel (v'² = 2 b (d − v' dt)), so it never
      passes the bound: the ranges are parameters of the solve, not only a clamp afterwards;
    - within its speed limit `max_velocity` (default: the servo's no-load speed);
    - |θ̈| ≤ `max_acceleration`.
    When these cannot all hold (already too fast near a bound), the acceleration limit wins.

    The scaling: 1 for the base and for joints away from their bounds, falling smoothly to
    `limit_scale_min` over the last `limit_zone` rad before a bound. The minimum-norm solutions
    then move a joint less the nearer it is to its bound, so reaching a bound is gradual instead
    of a switch (Chan & Dubey's joint-limit weighting)."""
    dt, amax, brake = params.dt, params.max_acceleration, params.brake_acceleration
    n = len(ws.idx_q)
    dist = ws.bound2 - q[ws.idx_q2]
    dist *= ws.sign2  # [to upper; to lower], negative when past
    np.maximum(dist, 0.0, out=dist)
    bdt = brake * dt
    v_lim = np.sqrt(dist * (2.0 * brake) + bdt * bdt)
    v_lim -= bdt
    np.minimum(v_lim, ws.vmax2, out=v_lim)
    v_lim *= ws.sign2
    v_lim -= v[ws.idx_v2]
    v_lim *= 1.0 / dt  # [hi; lo] before the acceleration limit
    hi = np.minimum(v_lim[:n], amax)
    lo = np.maximum(v_lim[n:], -amax)
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    near = np.minimum(dist[:n], dist[n:])
    s = near / ws.limit_zone(params.limit_zone)
    if min(s.tolist(), default=1.0) >= 1.0:
        return lo, hi, ws.ones_v
    np.minimum(s, 1.0, out=s)  # ≥ 0 already
    smin = params.limit_scale_min
    scale = ws.ones_v.copy()
    scale[ws.idx_v] = smin + (1.0 - smin) * s * s * (3.0 - 2.0 * s)
    return lo, hi, scale


def _world_wrench(ws: Workspace, base_wrench: np.ndarray) -> np.ndarray:
    return ws.kin.data.oMi[1].act(pin.Force(base_wrench)).vector


@dataclass
class _Rows:
    """The rows of one tick by level: strict, tracks (weighted), posture (weighted)."""

    strict_jac: np.ndarray
    strict_rhs: np.ndarray
    low_jac: np.ndarray
    low_rhs: np.ndarray
    post_jac: np.ndarray
    post_rhs: np.ndarray

    @classmethod
    def split(cls, stack: RowStack, jac: np.ndarray, rhs: np.ndarray) -> _Rows:
        a = stack.m_strict
        b = a + stack.m_low
        return cls(jac[:a], rhs[:a], jac[a:b], rhs[a:b], jac[b:], rhs[b:])


def _rows(ws: Workspace, kin: Kinematics, t: float, tracks: Sequence[Track],
          contacts: Sequence[ContactTrack], errors: dict[str, float]) -> _Rows:
    """The rows of one tick (copies), their errors added to `errors`."""
    stack = ws.stack(contacts, tracks)
    jac, rhs, errs = stack.assemble(kin, t, kin.v)
    errors.update(errs)
    return _Rows.split(stack, jac.copy(), rhs.copy())

@dataclass
class _ActiveSet:
    """The joint-range rows of one try: joint index → the θ̈ it is held at and the bound's side
    (+1 upper, −1 lower), and the other bound rows (the base's tilt, once it binds)."""

    limits: dict[int, float] = field(default_factory=dict)
    sides: dict[int, int] = field(default_factory=dict)
    bounds: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def copy(self) -> _ActiveSet:
        return _ActiveSet(dict(self.limits), dict(self.sides), list(self.bounds))

    def warm_start(self) -> tuple[tuple[int, int], ...]:
        """The rows for the next tick's `State.active`."""
        return tuple((j, self.sides[j]) for j in sorted(self.limits))


@dataclass
class _Problem:
    """What every try of one tick shares: the state, the rows' Jacobian (their right-hand side
    is the try's), the joint box and the tilt row."""

    ws: Workspace
    params: SolverParams
    stack: RowStack
    jac: np.ndarray
    q: np.ndarray
    v: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scale: np.ndarray
    tilt: tuple[np.ndarray, float] | None


@dataclass
class _Support:
    """What the consistency check needs besides θ̈: the support polygon, friction, the CoM."""

    polygon: np.ndarray
    mu: float
    com: np.ndarray
    vcom: np.ndarray


@dataclass
class _Levels:
    """The levels solved with their joint-range rows (`_solve_levels`)."""

    a: np.ndarray
    damping: float  # SR-inverse k of the track level
    manipulability: float
    rank: int  # of the strict rows
    clipped: bool  # rows could not all be met: some joint was clipped to max_acceleration
    active: _ActiveSet  # the range rows this θ̈ was solved with (and only those)


@dataclass
class _Try:
    """One try at the tick: the levels solved, checked and, when the check failed, corrected."""

    levels: _Levels
    check: Check  # of the final θ̈
    failed: list[str]  # the checks the uncorrected θ̈ failed
    corrected: bool  # the correction ran and its θ̈ is `levels`
    rejected: bool  # the correction was needed, and every try of it was rejected
    track_scale: float = 1.0  # the drive the tracks in `gave_way` kept
    gave_way: tuple[str, ...] = ()

    @property
    def valid(self) -> bool:
        return not any(f in _VALIDITY for f in self.check.failed)

    @property
    def ok(self) -> bool:
        """Valid, and no correction it needed was rejected."""
        return self.valid and not self.rejected


_NO_CHECK = Check(np.full(6, np.nan), np.full(2, np.nan), np.nan, np.full(2, np.nan), np.nan, [])


def solve(ws: Workspace, state: State, tracks: Sequence[Track],
          contacts: Sequence[ContactTrack], params: SolverParams) -> Solution:
    """Joint accelerations θ̈ for one tick, and the diagnostics of METHOD.md step 5.

    The tick is solved, checked (eq. 8) and, when the check fails, corrected (section 3). When
    the correction is rejected (it would need more than `max_acceleration`) or leaves the motion
    invalid, that motion is never the answer: the fallback (`_fallback`) tries the tick again
    with the choreography's tracks giving way, down to every track only braking."""
    q, v, t = state.q, state.v, state.t
    kin = ws.kin.update(q, v)
    polygon = ws.hull.polygon(kin.data, [c.contact for c in contacts])
    balancing = ws.free and bool(contacts) and params.consistency
    stack = ws.stack(contacts, tracks)
    # CoM targets held where the CoM can rest: the ZMP's region (zmp_margin inside the polygon)
    # less the capture point's margin.
    jac, rhs, errors = stack.assemble(
        kin, t, v, support=polygon if balancing and params.com_in_support else None,
        margin=params.zmp_margin + params.capture_margin)
    lo, hi, scale = joint_box(ws, q, v, params)
    tilt = None
    if ws.free and params.max_tilt is not None:
        tilt = tilt_row(kin, v, params.max_tilt, params.brake_acceleration,
                        params.max_acceleration, params.dt)
    problem = _Problem(ws, params, stack, jac, q, v, lo, hi, scale, tilt)
    support = None
    if ws.free and contacts:
        com, vcom = kin.com()[:2]
        support = _Support(polygon, min(c.contact.mu for c in contacts), com.copy(),
                           vcom.copy())
    first = _attempt(problem, rhs, state.active, support)
    chosen = first
    if balancing and support is not None and not first.ok:
        chosen = _fallback(problem, rhs, support, first)
    gave_way = tuple(dict.fromkeys(stack.held + chosen.gave_way))
    lv, chk = chosen.levels, chosen.check
    return Solution(a=lv.a, wrench=chk.wrench, zmp=chk.zmp, polygon=polygon,
                    valid=chosen.valid, failed=list(first.failed), corrected=chosen.corrected,
                    zmp_margin=chk.zmp_margin, capture_point=chk.capture_point,
                    capture_margin=chk.capture_margin, track_errors=errors,
                    damping=lv.damping, manipulability=lv.manipulability, high_rank=lv.rank,
                    limited=[ws.names[i] for i in sorted(lv.active.limits)]
                    + ["base_tilt"] * bool(lv.active.bounds),
                    active=lv.active.warm_start(), track_scale=chosen.track_scale,
                    gave_way=gave_way)


def _attempt(pb: _Problem, rhs: np.ndarray, warm: tuple[tuple[int, int], ...],
             support: _Support | None) -> _Try:
    """One try: the levels from the warm-start range rows `warm`, the check and, when it
    fails, the correction."""
    active = _ActiveSet()
    for j, side in warm:
        active.limits[j] = float(pb.hi[j] if side > 0 else pb.lo[j])
        active.sides[j] = side
    plain = _solve_levels(pb, rhs, active, None, pb.ws.zero_v, set(active.limits))
    if support is None:
        return _Try(plain, _NO_CHECK, [], corrected=False, rejected=False)
    chk = _check(pb.ws, pb.params, pb.q, pb.v, plain.a, support)
    if not pb.params.consistency or chk.valid:
        return _Try(plain, chk, list(chk.failed), corrected=False, rejected=False)
    fixed = _corrected(pb, rhs, chk, support, plain.active)
    if fixed is None:
        return _Try(plain, chk, list(chk.failed), corrected=False, rejected=True)
    levels, after = fixed
    return _Try(levels, after, list(chk.failed), corrected=True, rejected=False)


def _fallback(pb: _Problem, rhs: np.ndarray, support: _Support, first: _Try) -> _Try:
    """The tick again with tracks giving way, when the first try's correction was rejected or
    left it invalid. The tracks that give way keep each of `fallback_scales` of their drive
    (K_p clip(e) + the target's feed-forward, `RowStack.drive`) and all of their damping
    −K_d J v, so at scale 0 they brake: first the choreography's tracks, then (scale 0) every
    track, the balance tracks and the posture too. Each try starts cold (its range rows are its
    own). The first try that is valid and needed no rejected correction is taken; else the
    first valid one (the motion as asked when it is); else the one whose ZMP is furthest
    inside, reported invalid."""
    tries = [first]
    plan = [(float(s), False, False) for s in pb.params.fallback_scales] + [(0.0, True, False),
                                                                            (0.0, True, True)]
    done: set[tuple[float, tuple[str, ...], bool]] = set()
    for track_scale, everything, coast in plan:
        mask, names = pb.stack.yielding(everything)
        if not names or (track_scale, names, coast) in done:
            continue  # nothing gives way here, or these tracks were tried at this scale
        done.add((track_scale, names, coast))
        scaled = rhs - (1.0 - track_scale) * (pb.stack.drive * mask)
        if coast:
            scaled += pb.stack.damping * mask
        attempt = _attempt(pb, scaled, (), support)
        attempt.track_scale, attempt.gave_way = track_scale, names
        if attempt.ok:
            return attempt
        tries.append(attempt)
    for attempt in tries:
        if attempt.valid:
            return attempt
    return max(tries, key=lambda attempt: attempt.check.zmp_margin)


def _solve_levels(pb: _Problem, rhs: np.ndarray, active: _ActiveSet,
                  extra: tuple[np.ndarray, np.ndarray] | None, offset: np.ndarray,
                  hinted: set[int]) -> _Levels:
    """Levels, each in the null space of those before: contacts and user-strict tracks (eqs.
    1–2, then the null-space damping of eq. 3), joint ranges/speeds, the correction's base rows
    when given, tracks (SR-inverse, eqs. 4–7), posture. Strict levels only conflict when the
    demand is infeasible; then the earlier one wins. Rows for joints that would leave their
    range are added to `active` and the levels below the first solved again. `hinted`: the
    range rows already in `active` from the warm start, each dropped (and the levels solved
    again) when the solve does not need it. The result carries the range rows its θ̈ was solved
    with (`active` may hold more: rows added after it that could not be kept)."""
    ws, params, stack, jac = pb.ws, pb.params, pb.stack, pb.jac
    limits, sides, bounds, tilt = active.limits, active.sides, active.bounds, pb.tilt
    # Null-space damping −K_D N₁ D v (eq. 3) as a shift of the offset: the strict rows take
    # back its part in their row space, which leaves exactly N₁ of it (see stacked_levels).
    damp = pb.scale * pb.scale * pb.v
    start = offset - params.nullspace_damping * damp
    best = None
    for _ in range(params.limit_iterations + 1):
        used = active.copy()
        result = _levels(ws, stack, jac, rhs, limits, bounds, extra, start, pb.scale, params)
        if (hinted or best is not None) and \
                _contact_residual(stack, jac, rhs, result[0]) > 1e-6:
            if hinted:  # a warm start the contacts cannot hold: start cold
                _drop(limits, sides, hinted, set(hinted))
                continue
            if best is not None:
                break  # these range rows and the contacts cannot all hold: the contacts win
        if hinted and _drop(limits, sides, hinted, _unneeded(hinted, limits, sides, result[4])):
            continue  # solved again without the warm-start rows it did not need
        best = (result, used)
        added = _add_limits(ws, result[0], pb.lo, pb.hi, limits, sides)
        if tilt is not None and not bounds and float(tilt[0] @ result[0]) > tilt[1] + 1e-9:
            bounds.append(tilt)
            added = True
        if not added:
            break
    if best is None:  # every pass went to dropping warm-start rows: the last one is cold
        best = (result, used)
    (a, k, w, rank, _), used = best
    # Last resort when the rows could not all be met: no joint is ever asked for more than
    # max_acceleration. (Range rows that conflict with the contacts give way to them; the
    # integrator's clamp is then the net.)
    joints = a[ws.idx_v]
    clipped = bool(np.abs(joints).max(initial=0.0) > params.max_acceleration)
    if clipped:
        a[ws.idx_v] = np.clip(joints, -params.max_acceleration, params.max_acceleration)
    return _Levels(a, k, w, rank, clipped, used)


def _unneeded(hinted: set[int], limits: dict[int, float], sides: dict[int, int],
              duals: np.ndarray | None) -> set[int]:
    """The warm-start rows the solve does not need: those whose dual pulls the joint toward
    its bound (`stacked_levels`: a row for θ̈ ≤ b is needed where y ≤ 0, θ̈ ≥ b where y ≥ 0).
    Without duals (the levels were solved one by one) all of them, to start cold."""
    if duals is None:
        return set(hinted)
    return {j for j, y in zip(limits, duals.tolist(), strict=True)
            if j in hinted and sides[j] * y > 0.0}


def _drop(limits: dict[int, float], sides: dict[int, int], hinted: set[int],
          joints: set[int]) -> bool:
    """Remove these range rows (and from the warm start). True when any were removed."""
    for j in joints:
        limits.pop(j, None)
        sides.pop(j, None)
    hinted -= joints
    return bool(joints)


def _levels(ws: Workspace, stack: RowStack, jac: np.ndarray, rhs: np.ndarray,
            limits: dict[int, float], bounds: list[tuple[np.ndarray, float]],
            extra: tuple[np.ndarray, np.ndarray] | None,
            start: np.ndarray, scale: np.ndarray, params: SolverParams
            ) -> tuple[np.ndarray, float, float, int, np.ndarray | None]:
    """One pass over the levels: (θ̈, SR damping k and manipulability w of the track level, rank
    of the contact rows, the duals of the joint-range rows in `limits` order or None when the
    levels were solved one by one). One Cholesky of the stacked rows when that is exact, else
    level by level. The strict levels: contacts and `high` tracks, joint-range rows (`limits`, joint
    index → θ̈) and other bound rows (`bounds`: the base's tilt), the correction's base rows
    (`extra`)."""
    m1 = stack.m_strict
    strict_jac, strict_rhs, eps = [jac[:m1]], [rhs[:m1]], [DAMP_EPS]
    if limits:
        strict_jac.append(ws.eye_rows[list(limits)])
        strict_rhs.append(np.fromiter(limits.values(), float, len(limits)))
        eps.append(DAMP_EPS)
    if bounds:
        strict_jac.append(np.array([row for row, _ in bounds]))
        strict_rhs.append(np.array([value for _, value in bounds]))
        eps.append(DAMP_EPS)
    if extra is not None:
        strict_jac.append(extra[0])
        strict_rhs.append(extra[1])
        eps.append(EXACT_EPS)
    all_jac, all_rhs = jac, rhs
    if len(eps) > 1:
        all_jac = np.concatenate(strict_jac + [jac[m1:]])
        all_rhs = np.concatenate(strict_rhs + [rhs[m1:]])
    fast = stacked_levels(start, all_jac, all_rhs, scale,
                          [(len(r), e) for r, e in zip(strict_rhs, eps, strict=True)],
                          stack.m_low, stack.m_post, params.sr_k0, params.sr_w0)
    if fast is not None:
        return fast[0], fast[1], fast[2], m1, fast[3][m1:m1 + len(limits)]
    return (*_levels_one_by_one(_Rows.split(stack, jac, rhs), strict_jac, strict_rhs, eps,
                                start, scale, params), None)


def _levels_one_by_one(rows: _Rows, strict_jac: list, strict_rhs: list, eps: list[float],
                       start: np.ndarray, scale: np.ndarray, params: SolverParams
                       ) -> tuple[np.ndarray, float, float, int]:
    """The levels in turn (also the reference the stacked solve is tested against)."""
    a, null, rank = strict_level(start, None, strict_jac[0], strict_rhs[0], scale, eps[0])
    for jac, rhs, e in zip(strict_jac[1:], strict_rhs[1:], eps[1:], strict=True):
        a, null, _ = strict_level(a, null, jac, rhs, scale, e)
    has_posture = bool(len(rows.post_rhs))
    a, null, k, w = best_effort_level(a, null, rows.low_jac, rows.low_rhs, scale, params.sr_k0,
                                      params.sr_w0, need_null=has_posture)
    if has_posture:
        a, _, _, _ = best_effort_level(a, null, rows.post_jac, rows.post_rhs, scale,
                                       params.sr_k0, params.sr_w0, need_null=False)
    return a, k, w, rank


def _contact_residual(stack: RowStack, jac: np.ndarray, rhs: np.ndarray, a: np.ndarray
                      ) -> float:
    """Largest violation of the strict contact (and user-strict) rows by θ̈."""
    m1 = stack.m_strict
    if not m1:
        return 0.0
    return float(np.abs(jac[:m1] @ a - rhs[:m1]).max())


def _add_limits(ws: Workspace, a: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                limits: dict[int, float], sides: dict[int, int], per_pass: int = 3) -> bool:
    """Add strict rows θ̈_j = bound for the joints whose θ̈_j leaves its interval furthest (an
    active set over the box of `joint_box`), at most `per_pass` at a time: the levels are solved
    again with them before the next ones are judged, because fixing one joint often brings the
    others back inside, and fixing all violators at once can ask the contacts for the impossible.
    True when rows were added."""
    aj = a[ws.idx_v]
    excess = np.maximum(aj - hi, lo - aj)
    if not excess.max(initial=0.0) > 1e-9:
        return False
    added = 0
    for i in np.argsort(-excess).tolist():
        if excess[i] <= 1e-9 or added == per_pass:
            break
        if i not in limits:
            upper = aj[i] > hi[i]
            limits[i] = float(hi[i] if upper else lo[i])
            sides[i] = 1 if upper else -1
            added += 1
    return added > 0

def _check(ws: Workspace, params: SolverParams, q, v, a, support: _Support) -> Check:
    base = pin.rnea(ws.model, ws.dyn, q, v, a)[:6]
    return check(_world_wrench(ws, base), support.polygon, support.mu, support.com,
                 support.vcom, params.capture_margin, params.ground_z,
                 check_capture=params.capture, zmp_margin=params.zmp_margin)


def _corrected(pb: _Problem, rhs: np.ndarray, chk: Check, support: _Support,
               active: _ActiveSet) -> tuple[_Levels, Check] | None:
    """The correction: the rows for every check the motion failed, and if the re-solve then
    fails others, their rows too (once). A correction that needs more than `max_acceleration`
    of any joint (an infeasible demand: the base or a joint would have to accelerate wildly, or
    a joint at its bound leaves the rest too little) is no correction: it is rejected, and the
    caller falls back (`_fallback`) rather than inject that momentum or keep the motion that
    failed. (Dropping the capture rows then, to keep at least the ZMP inside, was tried: it
    lets the CoM run outward, as METHOD.md warns, and the next ticks fail worse.) Nor is a
    correction that leaves invalid a motion that failed only a margin: a margin is never worth
    a validity test (the base rows leave the yaw moment free; when the yaw row its re-solve
    adds is rejected, the try without it can be twisting the soles loose). Returns the last
    try that was not rejected, with its check, or None; every try starts from a copy of
    `active`, the range rows of the uncorrected solve, so a rejected try leaves nothing behind."""
    params = pb.params
    rows_for = set(chk.failed)
    result = None
    for _ in range(2):
        levels = _correct(pb, rhs, chk, support, active.copy(), rows_for)
        if levels.clipped or np.abs(levels.a).max() > params.max_acceleration + 1e-9:
            break
        after = _check(pb.ws, params, pb.q, pb.v, levels.a, support)
        result = (levels, after)
        invalid = _invalid(after)
        if invalid <= rows_for:
            break
        rows_for |= invalid
    if result is not None and _invalid(result[1]) and not _invalid(chk):
        return None
    return result


def _invalid(chk: Check) -> set[str]:
    """The validity tests a check failed (not the margins)."""
    return {f for f in chk.failed if f in _VALIDITY}


def _correct(pb: _Problem, rhs: np.ndarray, chk: Check, support: _Support,
             active: _ActiveSet, rows_for: set[str]) -> _Levels:
    """Section 3: an admissible wrench w* for the figure as one rigid body (`admissible_wrench`)
    and the rigid-body motion θ̈_rb that realises it (base acceleration from the locked-joint
    inertia, joints at rest); then the solve again from θ̈_rb with strict rows on the contact
    wrench w(θ̈) = X_B (A_B θ̈ + b_B) (world frame, X_B the base's force transform):
    - always its ZMP at p*, the ZMP of w*: n_x − p_y f_z + z₀ f_y = 0, n_y − z₀ f_x + p_x f_z = 0;
    - its force f = f* when the motion pulled, slipped or let the capture point out
      (`rows_for` holds "pull", "friction" or "capture"): f_xy = m ω² (c − p*) steers the
      capture point back, and the ground pushes at least 0.2 m g;
    - its yaw moment about p* limited as in w* when "yaw" failed.
    Only these rows, not all six base rows of the paper: the moment about the CoM (the rate of
    the centroidal angular momentum) stays free for the tracks below when only the ZMP failed
    (a punch's reaction is taken up by the body turning a little; with the force rows always
    there, a fast punch on human34 over-constrained the correction until none fitted), while
    θ̈_rb, the least-norm solve's starting point, is the motion of w*, whose force is the one
    consistent with p* (f_xy = m ω² (c − p*)): the body stays near moving as one piece instead
    of spinning to give a track the CoM acceleration the ZMP does not allow. The rows join the
    strict levels just below contacts and joint ranges: when they conflict (a joint at its
    bound), the ranges and contacts win and the wrench is met as closely as the remaining
    freedom allows."""
    ws, params, q, v, com = pb.ws, pb.params, pb.q, pb.v, support.com
    target, p = admissible_wrench(chk, support.polygon, support.mu, ws.mass, com,
                                  zmp_margin=params.zmp_margin,
                                  capture_target=params.capture_target,
                                  capture_gain=params.capture_gain, z0=params.ground_z)
    mass_rows = pin.crba(ws.model, ws.dyn, q)[:6]
    bias = pin.rnea(ws.model, ws.dyn, q, v, ws.zero_v)[:6]
    a_rb = np.zeros(ws.nv)
    target_base = ws.kin.data.oMi[1].actInv(pin.Force(target)).vector
    a_rb[:6] = np.linalg.solve(mass_rows[:, :6], target_base - bias)
    xf = ws.kin.data.oMi[1].toDualActionMatrix()  # base-frame wrench → world, about the origin
    z0, (px, py) = params.ground_z, p
    sel = [[0.0, z0, -py, 1.0, 0.0, 0.0], [-z0, 0.0, px, 0.0, 1.0, 0.0]]
    goal = [0.0, 0.0]
    # Rows scaled to accelerations (forces by m, moments by m h²) so that the strict solver's
    # damping of small singular values means the same here as for the kinematic rows.
    h = max(com[2] - params.ground_z, 0.05)
    moment_scale, force_scale = 1.0 / (ws.mass * h * h), 1.0 / ws.mass
    scales = [moment_scale, moment_scale]
    if rows_for & {"pull", "friction", "capture"}:
        sel += np.eye(6)[:3].tolist()
        goal += target[:3].tolist()
        scales += [force_scale] * 3
    if "yaw" in rows_for:
        sel.append([py, -px, 0.0, 0.0, 0.0, 1.0])
        goal.append(float(target[5] - (px * target[1] - py * target[0])))
        scales.append(moment_scale)
    sel_m = np.array(sel) @ xf
    sc = np.array(scales)
    rows = sc[:, None] * (sel_m @ mass_rows)
    goal_rhs = sc * (np.array(goal) - sel_m @ bias)
    return _solve_levels(pb, rhs, active, (rows, goal_rhs), a_rb, set())
