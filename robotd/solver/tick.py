"""One tick's problem (`Tick`): what every try at the tick shares (the state, the rows' Jacobian,
the joint box, the tilt row, the support), and the levels solved over an active set of limits
(`solve_levels`).

Levels, each in the null space of those before: contacts and user-strict tracks (eqs. 1–2, then
the null-space damping of eq. 3), joint ranges/speeds and the base's tilt (the active set), the
correction's base rows when given, tracks (SR-inverse, eqs. 4–7), posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robotd.solver.active_set import ActiveRows, ActiveSet
from robotd.solver.consistency import CheckResult, check
from robotd.solver.levels import (
    LevelPass,
    LevelRows,
    levels_one_by_one,
    stacked_levels,
    strict_level,
)
from robotd.solver.limits import JointBox, TiltRow
from robotd.solver.linalg import DAMP_EPS
from robotd.solver.params import SolverParams
from robotd.solver.rows import RowStack
from robotd.solver.workspace import Workspace

# The correction's base rows are met exactly unless rank deficient: damping them (as kinematic
# rows near a singularity are) would leave the wrench short of admissible, and a correction that
# needs too much is rejected whole instead (see `robotd.solver.correction`).
EXACT_EPS = 1e-6
# A tick keeps its contacts when θ̈ meets their rows to this (m/s², rad/s²), or as closely as
# the contacts alone meet them (`Tick.contact_acceleration`): rounding, where a clip or a strict
# track that pulls a contact away leaves 0.01 and more. A joint keeps its box within BOX_TOL.
CONTACT_TOL = 1e-5
BOX_TOL = 1e-9
CLAMP_TOL = 1e-9  # rad: what the integrator's clamp lets pass as rounding (`integrate`)


@dataclass
class Support:
    """What the consistency check needs besides θ̈: the support polygon, friction, the CoM."""

    polygon: np.ndarray
    edges: list  # the polygon's (`polygon_edges`; empty when it has fewer than 3 corners)
    mu: float
    com: np.ndarray
    vcom: np.ndarray


@dataclass
class Levels:
    """The levels solved with their active set (`Tick.solve_levels`)."""

    a: np.ndarray
    damping: float  # SR-inverse k of the track level
    manipulability: float
    rank: int  # of the strict rows
    clipped: bool  # rows could not all be met: some joint was clipped to max_acceleration
    active: ActiveRows  # the bound rows this θ̈ was solved with (and only those)
    start: np.ndarray | None = None  # where the least-norm solve started (`strict_broken`)


@dataclass
class Tick:
    """What every try at one tick shares: the state, the rows' Jacobian (their right-hand side
    is the try's), the joint box, the tilt row (None: it cannot bind) and the support (None: no
    consistency check: a fixed base or no contacts)."""

    ws: Workspace
    params: SolverParams
    stack: RowStack
    jac: np.ndarray
    q: np.ndarray
    v: np.ndarray
    box: JointBox
    tilt: TiltRow | None
    support: Support | None
    # The `high` tracks solved as tracks (SR-inverse, below the contacts, ranges and the
    # correction) instead of strict rows: the last step of the fallback, when physics cannot
    # follow them (`robotd.solver.solve._fallback`).
    demoted: bool = False
    chain: np.ndarray | None = None  # per joint: on an active contact's chain (None: none is)

    @property
    def m_strict(self) -> int:
        """The strict rows of the stack in this tick's solve (contacts, then `high` tracks
        unless `demoted`)."""
        return self.stack.m_contacts if self.demoted else self.stack.m_strict

    @property
    def m_low(self) -> int:
        """The stack's rows on the track level in this tick's solve."""
        return self.stack.m_low + self.stack.m_strict - self.m_strict

    def solve_levels(self, rhs: np.ndarray, active: ActiveSet, extra: LevelRows | None,
                     offset: np.ndarray) -> Levels:
        """The levels with the limits as an active set: strict levels only conflict when the
        demand is infeasible, and then the earlier one wins. Rows for joints that would leave
        their box (and the tilt row) are added to `active` and the levels solved again. Rows on
        probation in `active` (a warm start) are each dropped, and the levels solved again, when
        the solve does not need them. The result carries the rows its θ̈ was solved with
        (`active` may hold more: rows added after it that could not be kept). `extra`: the
        correction's base rows, `offset`: where the least-norm solve starts."""
        params = self.params
        # Null-space damping −K_D N₁ D v (eq. 3) as a shift of the offset: the strict rows take
        # back its part in their row space, which leaves exactly N₁ of it (see stacked_levels).
        damp = self.box.scale * self.box.scale * self.v
        start = offset - params.nullspace_damping * damp
        best: tuple[LevelPass, ActiveRows] | None = None
        for _ in range(params.limit_iterations + 1):
            used = active.save()
            result = self.level_pass(rhs, active, extra, start)
            if (active.hinted or best is not None) and \
                    not self.strict_held(rhs, result.a, start):
                if active.hinted:  # a warm start the contacts cannot hold: start cold
                    active.drop(active.hinted)
                    continue
                if best is not None:
                    break  # these range rows and the contacts cannot all hold: the contacts win
            if active.hinted and active.drop(active.unneeded(result.duals)):
                continue  # solved again without the warm-start rows it did not need
            best = (result, used)
            added = active.add_violators(result.a[self.ws.idx_v], self.box)
            added = active.bind_tilt(self.tilt, result.a) or added
            if not added:
                break
        if best is None:  # every pass went to dropping warm-start rows: the last one is cold
            best = (result, used)
        result, used = best
        a = result.a
        # Last resort when the rows could not all be met: no joint is ever asked for more than
        # max_acceleration. (Range rows that conflict with the contacts give way to them; the
        # integrator's clamp is then the net.)
        idx_v = self.ws.idx_v
        joints = a[idx_v]
        clipped = bool(np.abs(joints).max(initial=0.0) > params.max_acceleration)
        if clipped:
            a[idx_v] = np.clip(joints, -params.max_acceleration, params.max_acceleration)
        return Levels(a, result.damping, result.manipulability, result.rank, clipped, used,
                      start)

    def level_pass(self, rhs: np.ndarray, active: ActiveSet, extra: LevelRows | None,
                   start: np.ndarray) -> LevelPass:
        """One pass over the levels (the duals: of the joint rows in `active.joints` order).
        One Cholesky of the stacked rows when that is exact, else level by level. The strict
        levels: contacts and `high` tracks, the joint rows, the tilt row, the correction's base
        rows (`extra`)."""
        stack, jac = self.stack, self.jac
        m1 = self.m_strict
        strict = [LevelRows(jac[:m1], rhs[:m1])]
        eps = [DAMP_EPS]
        joints = active.joints
        if joints:
            strict.append(self.ws.joint_range.rows(joints))
            eps.append(DAMP_EPS)
        if active.tilt is not None:
            strict.append(active.tilt.rows())
            eps.append(DAMP_EPS)
        if extra is not None:
            strict.append(extra)
            eps.append(EXACT_EPS)
        all_jac, all_rhs = jac, rhs
        if len(eps) > 1:
            all_jac = np.concatenate([r.jac for r in strict] + [jac[m1:]])
            all_rhs = np.concatenate([r.rhs for r in strict] + [rhs[m1:]])
        params, scale = self.params, self.box.scale
        fast = stacked_levels(start, all_jac, all_rhs, scale,
                              [(len(r.rhs), e) for r, e in zip(strict, eps, strict=True)],
                              self.m_low, stack.m_post, params.sr_k0, params.sr_w0)
        if fast is not None:
            return LevelPass(fast.a, fast.damping, fast.manipulability, m1,
                             fast.duals[m1:m1 + len(joints)])
        by_level = stack.split(jac, rhs, self.demoted)
        return levels_one_by_one(strict, eps, by_level.low, by_level.post, start, scale,
                                 params.sr_k0, params.sr_w0)

    def contact_acceleration(self, rhs: np.ndarray, start: np.ndarray | None) -> np.ndarray:
        """J_c θ̈ of the contacts solved alone (the strict level of their rows only, from
        `start`, as the levels solve it): what the contacts are met to when nothing else
        competes with them."""
        m = self.stack.m_contacts
        jc = self.jac[:m]
        alone = strict_level(self.ws.zero_v if start is None else start, None, jc, rhs[:m],
                             self.box.scale, DAMP_EPS)
        return jc @ alone.a

    def strict_held(self, rhs: np.ndarray, a: np.ndarray, start: np.ndarray) -> bool:
        """Whether θ̈ `a` keeps the strict rows: each to 1e-6, or the contacts as they alone
        meet them from `start` (to `CONTACT_TOL`, as `strict_broken` counts them: near a
        singularity of the contacts the strict level damps them) and the other strict rows to
        1e-6."""
        if self.contact_residual(rhs, a) <= 1e-6:
            return True
        m, m1 = self.stack.m_contacts, self.m_strict
        if m1 > m and float(np.abs(self.jac[m:m1] @ a - rhs[m:m1]).max()) > 1e-6:
            return False
        return m > 0 and float(np.abs(self.jac[:m] @ a - self.contact_acceleration(
            rhs, start)).max()) <= CONTACT_TOL

    def contact_residual(self, rhs: np.ndarray, a: np.ndarray) -> float:
        """Largest violation of the strict contact (and user-strict) rows by θ̈."""
        m1 = self.m_strict
        if not m1:
            return 0.0
        return float(np.abs(self.jac[:m1] @ a - rhs[:m1]).max())

    def strict_broken(self, rhs: np.ndarray, lv: Levels) -> list[str]:
        """What the θ̈ of levels `lv` breaks of the strict constraints a tick must keep to be
        integrated: the contact rows, met as the contacts alone meet them from the same start
        (`contact_acceleration`: the strict level damps what it cannot meet without huge
        accelerations, two 5-DoF legs near straight, so "exactly" is as exactly as that), to
        `CONTACT_TOL`; and the box of every joint on an active contact's chain (`JointBox`, and
        its next position in range: outside them the integrator's clamp would act and move the
        sole). The contacts as "contacts", the joints by name; empty when it keeps them all."""
        out = []
        a = lv.a
        m = self.stack.m_contacts
        if m:
            got = self.jac[:m] @ a
            if float(np.abs(got - rhs[:m]).max()) > CONTACT_TOL and float(
                    np.abs(got - self.contact_acceleration(rhs, lv.start)).max()) > CONTACT_TOL:
                out.append("contacts")
        chain = self.chain
        if chain is not None:
            aj = a[self.ws.idx_v]
            box = self.box
            dt = self.params.dt
            qn = self.q[self.ws.idx_q] + (self.v[self.ws.idx_v] + aj * dt) * dt
            out_of = chain & ((aj > box.hi + BOX_TOL) | (aj < box.lo - BOX_TOL)
                              | (qn > self.ws.upper + CLAMP_TOL)
                              | (qn < self.ws.lower - CLAMP_TOL))
            if out_of.any():
                names = self.ws.names
                out += [names[j] for j in np.flatnonzero(out_of).tolist()]
        return out

    def check(self, a: np.ndarray) -> CheckResult:
        """The consistency check (eq. 8) of θ̈ `a` (needs `support`)."""
        ws, params, support = self.ws, self.params, self.support
        base = pin.rnea(ws.model, ws.dyn, self.q, self.v, a)[:6]
        wrench = ws.kin.data.oMi[1].act(pin.Force(base)).vector
        return check(wrench, support.polygon, support.mu, support.com, support.vcom,
                     params.capture_margin, params.ground_z, check_capture=params.capture,
                     zmp_margin=params.zmp_margin, edges=support.edges)
