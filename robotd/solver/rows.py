"""The rows of one tick, stacked by level into arrays made once per set of tracks.

Every track writes its Jacobian J, error r_d − r and drift J̇v into its own rows (`Track.fill`);
the feedback is then computed for all rows at once:

    r̈_ref − J̇v = K_p clip(r_d − r) − K_d J v − J̇v + [r̈_d + K_d ṙ_d]

with clip limiting the norm of each part of a track's error (`Track.clip_groups`), and the
feed-forward in brackets only for a moving target within `max_error` of the track: a target
further away is not being followed any more, so the track pulls toward it with a bounded
acceleration and damps its speed instead of racing after a target it cannot reach (which would
drive the rest of the body ever faster to keep up).

Levels, in order: strict (the contacts, then tracks of priority `high`), tracks (`low`), posture.

The drive of each row, K_p clip(r_d − r) + [r̈_d + K_d ṙ_d] (weighted like the row), is kept in
`drive` after `assemble`: a fallback of the solver scales it back for the tracks that give way
(`yielding`), which leaves them only their damping −K_d J v: they brake.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from robotd.solver.consistency import clamp_into, polygon_edges, shrink, signed_margin
from robotd.solver.levels import LevelRows

if TYPE_CHECKING:
    from robotd.solver.kinematics import Kinematics
    from robotd.solver.tracks.base import Track


class Assembled(NamedTuple):
    """The rows of one tick (`RowStack.assemble`; the arrays are the stack's, reused)."""

    jac: np.ndarray  # J, m × nv
    rhs: np.ndarray  # r̈_ref − J̇v
    errors: dict[str, float]  # |r_d − r| per track


class ByLevel(NamedTuple):
    """The rows of one tick split by level (`RowStack.split`)."""

    strict: LevelRows  # contacts and strict tracks
    low: LevelRows  # tracks (weighted)
    post: LevelRows  # posture (weighted)


class Yielding(NamedTuple):
    """The tracks that give way in a fallback (`RowStack.yielding`)."""

    mask: np.ndarray  # their rows (read-only)
    names: tuple[str, ...]


class RowStack:
    """Buffers and per-row constants (gains, weights, clip parts) for one ordered set of tracks.

    `assemble` is valid until the next call; the arrays it returns are reused."""

    def __init__(self, nv: int, contacts: Sequence[Track], tracks: Sequence[Track]):
        levels = (list(contacts) + [t for t in tracks if t.priority == "high"],
                  [t for t in tracks if t.priority == "low"],
                  [t for t in tracks if t.priority == "posture"])
        self.items: list[Track] = [t for level in levels for t in level]
        self.signature = self.signature_of(tracks)
        sizes = [t.n_rows for t in self.items]
        self.m_strict, self.m_low, self.m_post = (sum(t.n_rows for t in lv) for lv in levels)
        self.m_contacts = sum(c.n_rows for c in contacts)  # the first rows: the contacts'
        m = sum(sizes)
        starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.slices = [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:],
                                                             strict=True)]
        self.jac = np.zeros((m, nv))
        self.error = np.zeros(m)
        self.drift = np.zeros(m)
        drift_scale = np.repeat([float(t.drift_scale) for t in self.items], sizes)
        self._drift_scale = None if np.all(drift_scale == 1.0) else drift_scale
        self.names = [t.name for t in self.items]
        self.kp = np.repeat([float(t.gains.kp) for t in self.items], sizes)
        self.kd = np.repeat([float(t.gains.kd) for t in self.items], sizes)
        # the contacts' configured gains; their rows' own follow each step's dt (`for_step`)
        self._contact_gains = (self.kp[:self.m_contacts].copy(), self.kd[:self.m_contacts].copy())
        self._step: float | None = None
        weights = np.repeat([1.0] * len(levels[0]) + [float(t.weight) for t in self.items[
            len(levels[0]):]], sizes)
        self.weights = None if np.all(weights == 1.0) else weights
        self._wcol = None if self.weights is None else self.weights[:, None]
        self._wjac = np.zeros((m, nv))
        self._g_start, self._g_limit, self._row_part = self._clip_parts(m)
        self._t_start = starts[:-1].copy()
        self._t_limit2 = [t.max_error * t.max_error for t in self.items]
        self._report_mask = self._reported_rows(m)
        self._fills = [(t.fill, self.jac[sl], self.error[sl], self.drift[sl], i, sl)
                       for i, (t, sl) in enumerate(zip(self.items, self.slices, strict=True))]
        self._constant = [(t, sl) for t, sl in zip(self.items, self.slices, strict=True)
                          if t.constant_jacobian]
        self.drive = np.zeros(m)
        self.damping = np.zeros(m)  # K_d J v of each row (weighted), after `assemble`
        # The tracks whose horizontal target is held inside the support (`assemble`: the CoM).
        self._in_support = [(i, sl, t) for i, (t, sl) in enumerate(zip(self.items, self.slices,
                                                                        strict=True))
                            if t.in_support]
        self.held: tuple[str, ...] = ()  # after `assemble`: the tracks held inside
        self._yield_rows = {everything: self._yielding_rows(m, len(contacts), everything)
                            for everything in (False, True)}

    def _clip_parts(self, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The clip parts: (start row, limit) of each, and each row's part."""
        g_start, g_limit, row_part = [], [], np.zeros(m, dtype=int)
        for t, sl in zip(self.items, self.slices, strict=True):
            for a, b, limit in t.clip_groups():
                if not limit > 0:
                    raise ValueError(f"track {t.name!r}: clip limit must be positive")
                row_part[sl.start + a: sl.start + b] = len(g_start)
                g_start.append(sl.start + a)
                g_limit.append(float(limit))
        return np.array(g_start, dtype=int), np.array(g_limit), row_part

    def _reported_rows(self, m: int) -> np.ndarray | None:
        """The rows whose error norm each track reports (its `report_rows`; None: all)."""
        mask = np.ones(m)
        for t, sl in zip(self.items, self.slices, strict=True):
            if t.report_rows is not None:
                mask[sl] = 0.0
                mask[sl.start + t.report_rows[0]: sl.start + t.report_rows[1]] = 1.0
        return None if mask.all() else mask

    def _yielding_rows(self, m: int, n_contacts: int, everything: bool) -> Yielding:
        """The rows that give way in a fallback: the choreography's tracks (not the contacts,
        nor the balance tracks robotd adds), or every track."""
        mask = np.zeros(m, dtype=bool)
        names = []
        for k, (t, sl) in enumerate(zip(self.items, self.slices, strict=True)):
            if k < n_contacts or (t.balance and not everything):
                continue
            mask[sl] = True
            names.append(t.name)
        mask.flags.writeable = False
        return Yielding(mask, tuple(names))

    def for_step(self, dt: float) -> None:
        """The contact rows' gains for a step of `dt`: at least K_p = 1/dt², K_d = 1/dt, the
        configured ones when stiffer (`ContactTrack`). With the step's own dt the rows put a
        sole back where it was anchored after the integrator's step, whatever the step; gains
        of a shorter step than the one integrated overshoot (K_d dt > 2: the sole's velocity
        grows tick by tick), so a late tick's longer step needs its own."""
        if dt == self._step:
            return
        kp, kd = self._contact_gains
        mc = self.m_contacts
        np.maximum(kp, 1.0 / (dt * dt), out=self.kp[:mc])
        np.maximum(kd, 1.0 / dt, out=self.kd[:mc])
        self._step = dt

    @staticmethod
    def signature_of(tracks: Sequence[Track]) -> list[tuple]:
        """What of the tracks shapes a stack besides their identity."""
        return [(t.priority, t.weight, t.gains, t.n_rows) for t in tracks]

    def assemble(self, kin: Kinematics, t: float, v: np.ndarray, weighted: bool = True,
                 support: np.ndarray | None = None, margin: float = 0.0,
                 edges: list | None = None) -> Assembled:
        """The rows at time t; J and the right-hand side multiplied by the tracks' weights when
        `weighted`.

        `support` (the convex support polygon, world xy): the CoM tracks' targets are held at
        least `margin` inside it. A CoM can only rest where the ZMP can be, so a target further
        out (a CoM thrown at a sole's edge, or beyond it) is pulled toward the nearest point of
        the polygon shrunk by `margin` instead, without its feed-forward: otherwise the track
        keeps asking for an acceleration the ground cannot give, the correction lets it be made
        by spinning the body, and the spin grows until no motion is consistent. The error
        reported stays the one to the target as given; the tracks held are in `held`. `edges`:
        the support's (`polygon_edges`), when the caller has them already."""
        if self._constant:
            for track, sl in self._constant:
                self.jac[sl] = track.compute_jacobian(kin)
            self._constant = []
        moving = []
        for fill, jac, err, drift, i, sl in self._fills:
            target = fill(kin, t, jac, err, drift)
            if target is not None:
                moving.append((i, sl, target))
        e = self.error
        held: dict[int, float] = {}  # track index → |error| to the target as given
        if support is not None and len(support) >= 3 and self._in_support:
            held = self._hold_inside(t, support, margin, edges)
            if held:
                moving = [item for item in moving if item[0] not in held]
        self.held = tuple(self.names[i] for i in held)
        e2 = e * e
        g_limit = self._g_limit
        part = g_limit / np.maximum(np.sqrt(np.add.reduceat(e2, self._g_start)), g_limit)
        rhs = self.kp * e
        rhs *= part[self._row_part]
        drive = self.drive
        drive[:] = rhs
        damping = self.damping
        np.multiply(self.kd, self.jac @ v, out=damping)
        rhs -= damping
        if self._drift_scale is None:
            rhs -= self.drift
        else:
            rhs -= self.drift * self._drift_scale
        t_sq = np.add.reduceat(e2, self._t_start).tolist()
        for i, sl, target in moving:
            if t_sq[i] <= self._t_limit2[i]:
                feedforward = target.acceleration + self.kd[sl.start] * target.velocity
                rhs[sl] += feedforward
                drive[sl] += feedforward
        if self._report_mask is not None:
            t_sq = np.add.reduceat(e2 * self._report_mask, self._t_start).tolist()
        errors = dict(zip(self.names, map(math.sqrt, t_sq), strict=True))
        for i, norm in held.items():
            errors[self.names[i]] = norm
        if weighted and self.weights is not None:
            return self._weighted(rhs, errors)
        return Assembled(self.jac, rhs, errors)

    def _weighted(self, rhs: np.ndarray, errors: dict[str, float]) -> Assembled:
        """The rows (and the drive and damping) multiplied by the tracks' weights."""
        np.multiply(self.jac, self._wcol, out=self._wjac)
        rhs *= self.weights
        self.drive *= self.weights
        self.damping *= self.weights
        return Assembled(self._wjac, rhs, errors)

    def _hold_inside(self, t: float, support: np.ndarray, margin: float, edges: list | None
                     ) -> dict[int, float]:
        """Move the error of each CoM track whose target is not `margin` inside the support
        toward the nearest point of the shrunk polygon; {track index: |error| to the target as
        given} of those held."""
        e = self.error
        held = {}
        if edges is None:
            edges = polygon_edges(support)
        for i, sl, track in self._in_support:
            goal = track.target(t).value[:2]
            if signed_margin(support, goal, edges) >= margin:
                continue  # inside the shrunk polygon (cheaper than building it)
            inside = clamp_into(shrink(support, margin), goal)
            held[i] = math.sqrt(float(e[sl] @ e[sl]))
            e[sl.start: sl.start + 2] += inside - goal  # r_d − r toward the held target
        return held

    def yielding(self, everything: bool) -> Yielding:
        """The tracks that give way in a fallback: the choreography's tracks (`everything`
        False) or every track, never the contacts."""
        return self._yield_rows[everything]

    def split(self, jac: np.ndarray, rhs: np.ndarray, demoted: bool = False) -> ByLevel:
        """Rows of this stack (as `assemble` gives them) by level (views). `demoted`: the
        `high` tracks count as tracks (only the contacts are strict; `Tick.demoted`)."""
        a = self.m_contacts if demoted else self.m_strict
        b = self.m_strict + self.m_low
        return ByLevel(LevelRows(jac[:a], rhs[:a]), LevelRows(jac[a:b], rhs[a:b]),
                       LevelRows(jac[b:], rhs[b:]))
