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
from robotd.solver.linalg import damped_pinv, sr_inverse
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
    limit_iterations: int = 4

    @classmethod
    def from_robot(cls, robot: Robot, rate_hz: float | None = None, **overrides) -> SolverParams:
        c = robot.config.control
        b = c.balance
        values = dict(dt=1.0 / (rate_hz or c.rate_hz), nullspace_damping=c.nullspace_damping,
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
        self.names = [j.name for j in robot.joints]
        self.eye = np.eye(self.nv)
        self.zero_v = np.zeros(self.nv)


@dataclass
class _Level:
    jac: np.ndarray
    rhs: np.ndarray


def _stack(rows: list[tuple[np.ndarray, np.ndarray, float]], nv: int) -> _Level:
    if not rows:
        return _Level(np.zeros((0, nv)), np.zeros(0))
    return _Level(np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows]))


def _levels(ws: Workspace, params: SolverParams, v: np.ndarray, high: _Level, low: _Level,
            posture: _Level, offset: np.ndarray) -> tuple[np.ndarray, float, float, int]:
    """θ̈ = offset + Δ with Δ from the prioritised solve of the rows minus their part in `offset`.
    Returns (θ̈, SR damping k, manipulability w, rank of the strict rows)."""
    jh_pinv, proj_h, rank = damped_pinv(high.jac)
    rh = high.rhs - high.jac @ offset
    w_null = ws.eye - proj_h
    a1 = jh_pinv @ rh - params.nullspace_damping * (w_null @ v)  # θ̈_0 + θ̈_D
    s_mat = low.jac @ w_null
    s_star, k, w, proj_2 = sr_inverse(s_mat, params.sr_k0, params.sr_w0)
    z = s_star @ (low.rhs - low.jac @ (offset + a1))
    if posture.jac.shape[0]:
        n2 = ws.eye - proj_2
        wn = w_null @ n2
        s3 = posture.jac @ wn
        s3_star, _, _, _ = sr_inverse(s3, params.sr_k0, params.sr_w0)
        z = z + n2 @ (s3_star @ (posture.rhs - posture.jac @ (offset + a1 + w_null @ z)))
    return offset + a1 + w_null @ z, k, w, rank


def _limit_rows(ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float,
                active: dict[int, tuple[np.ndarray, np.ndarray, float]]) -> bool:
    """Add a strict row for each joint that would cross its range within the next tick (with the
    integrator's own prediction θ + (θ̇ + θ̈ dt) dt); the row brings it to rest at the bound
    (dead-beat: on the bound next tick, at rest the tick after). True when rows were added."""
    qj, vj, aj = q[ws.idx_q], v[ws.idx_v], a[ws.idx_v]
    pred = qj + (vj + aj * dt) * dt
    added = False
    for i in np.flatnonzero((pred > ws.upper + 1e-12) | (pred < ws.lower - 1e-12)):
        if i in active:
            continue
        bound = ws.upper[i] if pred[i] > ws.upper[i] else ws.lower[i]
        row = np.zeros(ws.nv)
        row[ws.idx_v[i]] = 1.0
        active[int(i)] = (row[None, :], np.array([(bound - qj[i] - vj[i] * dt) / dt**2]), 0.0)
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
        errors[c.name] = float(np.linalg.norm(c.compute_error(kin, c._still)[:3]))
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

    def solve_with_limits(extra: list, offset: np.ndarray):
        for _ in range(params.limit_iterations):
            high = _stack(high_rows + extra + list(limits.values()), nv)
            a, k, w, rank = _levels(ws, params, v, high, low, posture, offset)
            if not _limit_rows(ws, q, v, a, params.dt, limits):
                break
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
            a, k, w, rank = _correct(ws, params, q, v, chk, polygon, mu, com, solve_with_limits)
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
    base_rows = (mass_rows, target_base - bias, 0.0)
    return solve_with_limits([base_rows], a_rb)
