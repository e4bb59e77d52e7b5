"""The consistency solver, one tick: strict rows exactly (eqs. 1–3), tracks by SR-inverse in their
null space (4–7), a posture level beneath, joint-range rows, the consistency check (8) and, when it
fails, the rigid-body correction of section 3 with the capture-point margin of METHOD.md.

`solve` is a pure function of (workspace, state, tracks, contacts, params): the workspace only
holds Pinocchio scratch buffers for the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from robotd.model.robot import Robot, sole_corners
from robotd.solver.consistency import Check, admissible_wrench, check, support_polygon
from robotd.solver.kinematics import Kinematics
from robotd.solver.levels import best_effort_level, strict_level
from robotd.solver.tracks.base import Track
from robotd.solver.tracks.contact import ContactTrack

_VALIDITY = ("pull", "friction", "zmp")  # the three tests of eq. (8); "capture" is a margin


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
    zmp_margin: float = 0.005  # m: the corrected ZMP is put at least this far inside
    ground_z: float = 0.0
    limit_iterations: int = 6
    brake_acceleration: float = 20.0  # rad/s²: joints start braking toward a bound at this rate
    max_acceleration: float = 100.0  # rad/s²: no joint is asked for more
    limit_zone: float = 0.15  # rad before a range bound where a joint's weight falls …
    limit_scale_min: float = 0.1  # … to this

    @classmethod
    def from_robot(cls, robot: Robot, rate_hz: float | None = None, **overrides) -> SolverParams:
        c = robot.config.control
        b = c.balance
        values = dict(dt=1.0 / (rate_hz or c.rate_hz), nullspace_damping=c.nullspace_damping,
                      max_acceleration=c.max_acceleration,
                      brake_acceleration=min(c.brake_acceleration, c.max_acceleration),
                      sr_k0=c.sr_k0, sr_w0=c.sr_w0, capture_margin=b.capture_margin,
                      capture_target=b.capture_target, capture_gain=b.capture_gain)
        values.update(overrides)
        return cls(**values)


@dataclass
class State:
    t: float  # s since the choreography started
    q: np.ndarray  # nq, Pinocchio order
    v: np.ndarray  # nv


@dataclass
class Solution:
    a: np.ndarray  # θ̈, nv
    wrench: np.ndarray  # (f, n) the environment supplies: world frame, about the world origin
    zmp: np.ndarray  # (2,) of `wrench`
    polygon: np.ndarray  # K×2 support polygon of the active contacts (world xy)
    valid: bool  # final wrench passes every check
    failed: list[str]  # checks the uncorrected motion failed (pull, friction, zmp, capture)
    corrected: bool  # the correction ran
    zmp_margin: float  # m inside the polygon (negative outside), final
    capture_point: np.ndarray
    capture_margin: float
    track_errors: dict[str, float]  # |r_d − r| per track and contact (m or rad)
    damping: float  # SR-inverse k used on the track level
    manipulability: float  # w of the track level
    high_rank: int  # numerical rank of the strict rows
    limited: list[str] = field(default_factory=list)  # joints held at a range bound this tick


class Workspace:
    """Scratch buffers for one robot (Pinocchio data, index arrays)."""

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
        self.vmax = np.array([j.max_velocity for j in robot.joints])
        self.names = [j.name for j in robot.joints]
        self.zero_v = np.zeros(self.nv)


@dataclass
class _Level:
    jac: np.ndarray
    rhs: np.ndarray


def _stack(rows: list[tuple[np.ndarray, np.ndarray, float]], nv: int) -> _Level:
    if not rows:
        return _Level(np.zeros((0, nv)), np.zeros(0))
    return _Level(np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows]))


def _braking_speed(d: np.ndarray, brake: float, dt: float) -> np.ndarray:
    """Largest speed v' toward a bound d away that still lets the joint stop at the bound with
    deceleration `brake`, counting the distance covered during the tick itself:
    v'² = 2 brake (d − v' dt)."""
    bdt = brake * dt
    return np.sqrt(bdt * bdt + 2.0 * brake * d) - bdt


def joint_acceleration_bounds(ws: Workspace, q: np.ndarray, v: np.ndarray,
                              params: SolverParams) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint interval [lo, hi] of θ̈ that keeps each joint inside what it can do:

    - its velocity next tick stays within what still lets it stop at its range bound braking at
      `brake_acceleration` (counting the tick's own travel, so it never passes the bound) — the
      ranges are parameters of the solve, not only a clamp afterwards;
    - within its speed limit `max_velocity` (default: the servo's no-load speed);
    - |θ̈| ≤ `max_acceleration`.
    When these cannot all hold (already too fast near a bound), the acceleration limit wins."""
    dt, amax = params.dt, params.max_acceleration
    qj, vj = q[ws.idx_q], v[ws.idx_v]
    up = np.maximum(ws.upper - qj, 0.0)
    down = np.maximum(qj - ws.lower, 0.0)
    v_up = np.minimum(ws.vmax, _braking_speed(up, params.brake_acceleration, dt))
    v_down = np.minimum(ws.vmax, _braking_speed(down, params.brake_acceleration, dt))
    hi = np.minimum((v_up - vj) / dt, amax)
    lo = np.maximum((-v_down - vj) / dt, -amax)
    return np.minimum(lo, hi), np.maximum(lo, hi)


def joint_scale(ws: Workspace, q: np.ndarray, params: SolverParams) -> np.ndarray:
    """Column scaling of the solve (θ̈ = D x): 1 for the base and for joints away from their
    bounds, falling smoothly to `limit_scale_min` over the last `limit_zone` rad before a bound.
    The minimum-norm solutions then move a joint less the nearer it is to its bound, so reaching
    a bound is gradual instead of a switch (Chan & Dubey's joint-limit weighting)."""
    scale = np.ones(ws.nv)
    qj = q[ws.idx_q]
    dist = np.minimum(ws.upper - qj, qj - ws.lower)
    zone = np.minimum(params.limit_zone, 0.25 * (ws.upper - ws.lower))
    s = np.clip(dist / zone, 0.0, 1.0)
    scale[ws.idx_v] = params.limit_scale_min + (1.0 - params.limit_scale_min) * s * s * (3 - 2 * s)
    return scale


def _limit_rows(ws: Workspace, a: np.ndarray, bounds: tuple[np.ndarray, np.ndarray],
                active: dict[int, tuple[np.ndarray, np.ndarray, float]]) -> bool:
    """Add a strict row θ̈_j = bound for each joint whose θ̈_j leaves its interval (an active set
    over the box of `joint_acceleration_bounds`). True when rows were added."""
    lo, hi = bounds
    aj = a[ws.idx_v]
    added = False
    for i in np.flatnonzero((aj < lo - 1e-9) | (aj > hi + 1e-9)):
        if i in active:
            continue
        row = np.zeros(ws.nv)
        row[ws.idx_v[i]] = 1.0
        active[int(i)] = (row[None, :], np.array([hi[i] if aj[i] > hi[i] else lo[i]]), 0.0)
        added = True
    return added


def _world_wrench(ws: Workspace, base_wrench: np.ndarray) -> np.ndarray:
    return ws.kin.data.oMi[1].act(pin.Force(base_wrench)).vector


def solve(ws: Workspace, state: State, tracks: Sequence[Track],
          contacts: Sequence[ContactTrack], params: SolverParams) -> Solution:
    """Joint accelerations θ̈ for one tick, and the diagnostics of METHOD.md step 5."""
    q, v, t, nv = state.q, state.v, state.t, ws.nv
    kin = ws.kin.update(q, v)
    errors: dict[str, float] = {}
    high_rows, low_rows, posture_rows = [], [], []
    for c in contacts:
        row = c.row(kin, t)
        errors[c.name] = c.position_error(kin)
        high_rows.append(row)
    for track in tracks:
        jac, rhs, err = track.row(kin, t)
        errors[track.name] = err
        if track.priority == "high":
            high_rows.append((jac, rhs, err))
        elif track.priority == "low":
            low_rows.append((track.weight * jac, track.weight * rhs, err))
        else:
            posture_rows.append((track.weight * jac, track.weight * rhs, err))
    low, posture = _stack(low_rows, nv), _stack(posture_rows, nv)
    limits: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}

    high = _stack(high_rows, nv)
    bounds = joint_acceleration_bounds(ws, q, v, params)
    scale = joint_scale(ws, q, params)

    def solve_with_limits(extra: list, offset: np.ndarray):
        """Levels, each in the null space of those before: contacts and user-strict tracks
        (eqs. 1–2, then the null-space damping of eq. 3), joint ranges/speeds, the correction's
        base rows when given, tracks (SR-inverse, eqs. 4–7), posture. Strict levels only
        conflict when the demand is infeasible; then the earlier one wins. Rows for joints that
        would leave their range are added and the levels below the first solved again."""
        a0, n0, rank = strict_level(offset, None, high.jac, high.rhs, scale)
        a0 = a0 - params.nullspace_damping * scale * (n0 @ (scale * v))
        extra_level = _stack(extra, nv) if extra else None
        for _ in range(params.limit_iterations + 1):
            lim = _stack(list(limits.values()), nv)
            a, null, _ = strict_level(a0, n0, lim.jac, lim.rhs, scale)
            if extra_level is not None:
                a, null, _ = strict_level(a, null, extra_level.jac, extra_level.rhs, scale)
            has_posture = bool(posture.jac.shape[0])
            a, null, k, w = best_effort_level(a, null, low.jac, low.rhs, scale, params.sr_k0,
                                              params.sr_w0, need_null=has_posture)
            if has_posture:
                a, _, _, _ = best_effort_level(a, null, posture.jac, posture.rhs, scale,
                                               params.sr_k0, params.sr_w0, need_null=False)
            if not _limit_rows(ws, a, bounds, limits):
                break
        # Last resort when the rows could not all be met: no joint is ever asked for more than
        # max_acceleration. (Range rows that conflict with the contacts give way to them; the
        # integrator's clamp is then the net.)
        joints = a[ws.idx_v]
        if np.abs(joints).max(initial=0.0) > params.max_acceleration:
            a[ws.idx_v] = np.clip(joints, -params.max_acceleration, params.max_acceleration)
        return a, k, w, rank

    a, k, w, rank = solve_with_limits([], ws.zero_v)

    polygon = support_polygon([sole_corners(kin.data, c.contact) for c in contacts])
    corrected = False
    failed: list[str] = []
    com, vcom = kin.com()[0], kin.com()[1]
    if ws.free and contacts:
        mu = min(c.contact.mu for c in contacts)
        chk = _check(ws, params, q, v, a, polygon, mu, com, vcom)
        failed = list(chk.failed)
        if params.consistency and not chk.valid:
            fixed = _correct(ws, params, q, v, chk, polygon, mu, com, solve_with_limits)
            # A correction that needs more than the joints can give (an infeasible demand: the
            # base would have to accelerate wildly) is no correction: keep the motion as it was
            # and report it invalid rather than inject that momentum.
            if np.abs(fixed[0]).max() <= params.max_acceleration + 1e-9:
                a, k, w, rank = fixed
                corrected = True
                chk = _check(ws, params, q, v, a, polygon, mu, com, vcom)
    else:
        chk = Check(np.full(6, np.nan), np.full(2, np.nan), np.nan, np.full(2, np.nan), np.nan,
                    [])
    valid = not any(f in _VALIDITY for f in chk.failed)
    return Solution(a=a, wrench=chk.wrench, zmp=chk.zmp, polygon=polygon, valid=valid,
                    failed=failed, corrected=corrected, zmp_margin=chk.zmp_margin,
                    capture_point=chk.capture_point, capture_margin=chk.capture_margin,
                    track_errors=errors, damping=k, manipulability=w, high_rank=rank,
                    limited=[ws.names[i] for i in sorted(limits)])


def _check(ws: Workspace, params: SolverParams, q, v, a, polygon, mu, com, vcom) -> Check:
    base = pin.rnea(ws.model, ws.dyn, q, v, a)[:6]
    return check(_world_wrench(ws, base), polygon, mu, com, vcom, params.capture_margin,
                 params.ground_z, check_capture=params.capture)


def _correct(ws: Workspace, params: SolverParams, q, v, chk: Check, polygon, mu, com,
             solve_with_limits):
    """Section 3: an admissible wrench w* for the figure as one rigid body; the six base rows
    A_B θ̈ = w* − b_B added to the strict rows; the solve run on the difference from the
    rigid-body motion θ̈_rb (base acceleration from the locked-joint inertia, joints at rest)."""
    target, _ = admissible_wrench(chk, polygon, mu, ws.mass, com, zmp_margin=params.zmp_margin,
                                  capture_target=params.capture_target,
                                  capture_gain=params.capture_gain, z0=params.ground_z)
    target_base = ws.kin.data.oMi[1].actInv(pin.Force(target)).vector
    mass_rows = pin.crba(ws.model, ws.dyn, q)[:6]
    bias = pin.rnea(ws.model, ws.dyn, q, v, ws.zero_v)[:6]
    a_rb = np.zeros(ws.nv)
    a_rb[:6] = np.linalg.solve(mass_rows[:, :6], target_base - bias)
    # In terms of θ̈ = θ̈_rb + Δ the base rows read A_B Δ = 0; other rows lose their θ̈_rb part.
    # The base rows form a strict level of their own just below contacts and joint ranges: when
    # they conflict (a joint at its bound), the ranges and contacts win and the wrench is met as
    # closely as the remaining freedom allows.
    # Rows scaled to accelerations (forces by m, moments by m h²) so that the strict solver's
    # damping of small singular values means the same here as for the kinematic rows.
    h = max(com[2] - params.ground_z, 0.05)
    scale = np.repeat([1.0 / ws.mass, 1.0 / (ws.mass * h * h)], 3)[:, None]
    base_rows = (scale * mass_rows, scale[:, 0] * (target_base - bias), 0.0)
    return solve_with_limits([base_rows], a_rb)
