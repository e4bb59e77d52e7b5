"""The consistency solver, one tick: strict rows exactly (eqs. 1–3), tracks by SR-inverse in their
null space (4–7), a posture level beneath, joint-range and tilt rows as an active set, the
consistency check (8) and, when it fails, the rigid-body correction of section 3 with the
capture-point margin of METHOD.md, and when the correction is rejected, a fallback in which the
tracks give way (never the motion that failed).

`solve` is a pure function of (workspace, state, tracks, contacts, params): the workspace only
holds scratch buffers for the model. The parts: `tick` (the problem every try shares, the levels
over the active set), `active_set`, `limits/` (joint range, tilt), `correction`, `levels`
(the prioritised solves), `rows` (the tracks' rows), `consistency` (the check).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robotd.core.checks import Check
from robotd.solver.active_set import ActiveSet, Warm
from robotd.solver.compiled import native_solve
from robotd.solver.consistency import CheckResult, polygon_edges
from robotd.solver.correction import corrected
from robotd.solver.params import SolverParams
from robotd.solver.tick import Levels, Support, Tick
from robotd.solver.tracks.base import Track
from robotd.solver.tracks.contact import ContactTrack
from robotd.solver.workspace import Workspace

__all__ = ["Solution", "SolverParams", "State", "Workspace", "solve"]


@dataclass
class State:
    """What a tick is solved from."""

    t: float  # s since the choreography started
    q: np.ndarray  # nq, Pinocchio order
    v: np.ndarray  # nv
    # The joint-range rows the last tick ended with, (joint index, +1 upper / −1 lower bound):
    # a warm start. They join the first solve at this tick's bounds, and each one the solve
    # does not need (its dual says the joint would move inward) is dropped again.
    active: Warm = ()


@dataclass
class Solution:
    """One tick's θ̈ and its diagnostics (METHOD.md step 5)."""

    a: np.ndarray  # θ̈, nv
    wrench: np.ndarray  # (f, n) the environment supplies: world frame, about the world origin
    zmp: np.ndarray  # (2,) of `wrench`
    polygon: np.ndarray  # K×2 support polygon of the active contacts (world xy)
    valid: bool  # final wrench passes every check
    failed: list[Check]  # checks the uncorrected motion failed, in `Check` order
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
    active: Warm = ()  # the joint-range rows, for the next tick's State
    # (only those of the θ̈ returned: nothing of a rejected or discarded try)
    track_scale: float = 1.0  # share of their drive the tracks in `gave_way` kept: 1 normally,
    # less when the fallback ran (the correction was rejected) and they gave way this tick
    gave_way: tuple[str, ...] = ()  # the tracks that gave way this tick: CoM tracks whose
    # target was held inside the support, and the tracks the fallback scaled back
    demoted: bool = False  # the `high` tracks were solved as tracks (they gave way to physics)
    held: bool = False  # no try kept the strict constraints and was valid: `a` is zero and
    # the tick must not be integrated (the motion holds its pose); `hold_reason` says why
    hold_reason: str = ""


@dataclass
class _Try:
    """One try at the tick: the levels solved, checked and, when the check failed, corrected."""

    levels: Levels
    check: CheckResult  # of the final θ̈
    failed: list[Check]  # the checks the uncorrected θ̈ failed
    corrected: bool  # the correction ran and its θ̈ is `levels`
    rejected: bool  # the correction was needed, and every try of it was rejected
    broken: list[str]  # the strict constraints its θ̈ breaks (`Tick.strict_broken`)
    track_scale: float = 1.0  # the drive the tracks in `gave_way` kept
    gave_way: tuple[str, ...] = ()
    demoted: bool = False

    @property
    def valid(self) -> bool:
        return not any(f.validity for f in self.check.failed)

    @property
    def integrable(self) -> bool:
        """It keeps the strict constraints and is valid: it may be integrated."""
        return not self.broken and self.valid

    @property
    def ok(self) -> bool:
        """Integrable, and no correction it needed was rejected."""
        return self.integrable and not self.rejected


_NO_CHECK = CheckResult(np.full(6, np.nan), np.full(2, np.nan), np.nan, np.full(2, np.nan),
                        np.nan, [])


def solve(ws: Workspace, state: State, tracks: Sequence[Track],
          contacts: Sequence[ContactTrack], params: SolverParams) -> Solution:
    """Joint accelerations θ̈ for one tick, and the diagnostics of METHOD.md step 5.

    The tick is solved, checked (eq. 8) and, when the check fails, corrected (section 3). When
    the correction is rejected (it would need more than `max_acceleration`), leaves the motion
    invalid, or its θ̈ breaks a strict constraint (a contact, or a joint of a contact's chain
    leaving what it can stop in: `Tick.strict_broken`), that motion is never the answer: the
    fallback (`_fallback`) tries the tick again with the tracks giving way, down to every track
    coasting and the `high` tracks solved as tracks. When no try may be integrated, the
    Solution is `held` (zero θ̈, `hold_reason`): the caller must not integrate it.

    `params.solver` "native": the same tick by the compiled core (`robotd.solver.compiled`)."""
    if params.solver == "native":
        return Solution(**native_solve(ws, state, tracks, contacts, params))
    q, v, t = state.q, state.v, state.t
    kin = ws.kin.update(q, v)
    polygon = ws.hull.polygon(kin.data, [c.contact for c in contacts])
    balancing = ws.free and bool(contacts) and params.consistency
    stack = ws.stack(contacts, tracks)
    support = None
    if ws.free and contacts:
        com, vcom = kin.com()[:2]
        edges = polygon_edges(polygon) if len(polygon) >= 3 else []
        support = Support(polygon, edges, min(c.contact.mu for c in contacts), com.copy(),
                          vcom.copy())
    # CoM targets held where the CoM can rest: the ZMP's region (zmp_margin inside the polygon)
    # less the capture point's margin.
    held_in = balancing and params.com_in_support
    stack.for_step(params.dt)
    jac, rhs, errors = stack.assemble(
        kin, t, v, support=polygon if held_in else None,
        margin=params.zmp_margin + params.capture_margin,
        edges=support.edges if held_in else None)
    box = ws.joint_range.box(q, v, params)
    tilt = None if ws.tilt is None else ws.tilt.row(kin, v, params)
    chain = ws.chain_mask([c.contact for c in contacts]) if contacts else None
    tick = Tick(ws, params, stack, jac, q, v, box, tilt, support,
                chain=chain if chain is not None and chain.any() else None)
    first = _attempt(tick, rhs, state.active)
    chosen: _Try | None = first
    strict = balancing and support is not None
    if strict and not first.ok:
        chosen = _fallback(tick, rhs, first)
    if chosen is None:  # nothing may be integrated: the motion holds
        return _held(ws, first, polygon, errors, tuple(stack.names[len(contacts):]))
    gave_way = tuple(dict.fromkeys(stack.held + chosen.gave_way))
    lv, chk = chosen.levels, chosen.check
    return Solution(a=lv.a, wrench=chk.wrench, zmp=chk.zmp, polygon=polygon,
                    valid=chosen.valid, failed=list(first.failed), corrected=chosen.corrected,
                    zmp_margin=chk.zmp_margin, capture_point=chk.capture_point,
                    capture_margin=chk.capture_margin, track_errors=errors,
                    damping=lv.damping, manipulability=lv.manipulability, high_rank=lv.rank,
                    limited=lv.active.limited(ws.names), active=lv.active.warm_start(),
                    track_scale=chosen.track_scale, gave_way=gave_way, demoted=chosen.demoted)


def hold_reason(first: _Try) -> str:
    """Why no try of a tick could be integrated, from its first try (one line)."""
    if first.broken:
        joints = [b for b in first.broken if b != "contacts"]
        if joints:
            return ("no motion keeps the contacts with " + ", ".join(joints)
                    + " inside the range it can stop in")
        return "no motion keeps the contacts"
    failed = [f.value for f in first.check.failed if f.validity]
    return (f"every motion the tracks could give way to fails the consistency check "
            f"({', '.join(failed)}; ZMP {1e3 * first.check.zmp_margin:.1f} mm inside)")


def _held(ws: Workspace, first: _Try, polygon: np.ndarray, errors: dict[str, float],
          tracks: tuple[str, ...]) -> Solution:
    """The tick nothing may be integrated of: zero acceleration, `held`, and why."""
    chk = first.check
    return Solution(a=np.zeros(ws.nv), wrench=chk.wrench, zmp=chk.zmp, polygon=polygon,
                    valid=False, failed=list(first.failed), corrected=False,
                    zmp_margin=chk.zmp_margin, capture_point=chk.capture_point,
                    capture_margin=chk.capture_margin, track_errors=errors,
                    damping=first.levels.damping, manipulability=first.levels.manipulability,
                    high_rank=first.levels.rank, limited=[], active=(), track_scale=0.0,
                    gave_way=tracks,
                    held=True, hold_reason=hold_reason(first))


def _attempt(tick: Tick, rhs: np.ndarray, warm: Warm) -> _Try:
    """One try: the levels from the warm-start rows `warm`, the check and, when it fails, the
    correction."""
    plain = tick.solve_levels(rhs, ActiveSet.warm(warm, tick.box), None, tick.ws.zero_v)
    if tick.support is None:
        return _Try(plain, _NO_CHECK, [], corrected=False, rejected=False,
                    broken=tick.strict_broken(rhs, plain), demoted=tick.demoted)
    chk = tick.check(plain.a)
    if not tick.params.consistency or chk.valid:
        return _Try(plain, chk, list(chk.failed), corrected=False, rejected=False,
                    broken=tick.strict_broken(rhs, plain), demoted=tick.demoted)
    fixed = corrected(tick, rhs, chk, plain.active)
    if fixed is None:
        return _Try(plain, chk, list(chk.failed), corrected=False, rejected=True,
                    broken=tick.strict_broken(rhs, plain), demoted=tick.demoted)
    return _Try(fixed.levels, fixed.check, list(chk.failed), corrected=True, rejected=False,
                broken=tick.strict_broken(rhs, fixed.levels), demoted=tick.demoted)


def _fallback(tick: Tick, rhs: np.ndarray, first: _Try) -> _Try | None:
    """The tick again with tracks giving way, when the first try's correction was rejected,
    left it invalid or its θ̈ broke a strict constraint (`Tick.strict_broken`: a contact, or a
    joint of a contact's chain leaving what it can stop in). The tracks that give way keep
    each of `fallback_scales` of their drive (K_p clip(e) + the target's feed-forward,
    `RowStack.drive`) and all of their damping −K_d J v, so at scale 0 they brake: first the
    choreography's tracks, then (scale 0) every track, the balance tracks and the posture too,
    then every track coasting (no drive, no damping); last, when there are `high` tracks, they
    lose their strictness (`Tick.demoted`: solved as tracks, beneath the contacts, the ranges and
    the correction), braking and then coasting. Each try starts cold (its range rows are its
    own). The first try that is integrable and needed no rejected correction is taken; else
    the first integrable one (the motion as asked when it is); else None: nothing may be
    integrated, and the tick holds."""
    tries = [first]
    stack = tick.stack
    plan = [(float(s), False, False, False) for s in tick.params.fallback_scales] + [
        (0.0, True, False, False), (0.0, True, True, False)]
    if stack.m_strict > stack.m_contacts:
        plan += [(0.0, True, False, True), (0.0, True, True, True)]
    demoted = dataclasses.replace(tick, demoted=True)
    done: set[tuple[float, tuple[str, ...], bool, bool]] = set()
    for track_scale, everything, coast, demote in plan:
        mask, names = stack.yielding(everything)
        if not names or (track_scale, names, coast, demote) in done:
            continue  # nothing gives way here, or these tracks were tried at this scale
        done.add((track_scale, names, coast, demote))
        scaled = rhs - (1.0 - track_scale) * (stack.drive * mask)
        if coast:
            scaled += stack.damping * mask
        attempt = _attempt(demoted if demote else tick, scaled, ())
        attempt.track_scale, attempt.gave_way = track_scale, names
        if attempt.ok:
            return attempt
        tries.append(attempt)
    for attempt in tries:
        if attempt.integrable:
            return attempt
    return None
