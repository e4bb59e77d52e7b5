"""The compiled solver core (`robotd.solver._native`, C++ over Pinocchio in robotd/solver/native)
behind the Python `solve`'s signature: `control.solver: native` (SolverParams.solver).

The Python tracks and contacts are mirrored into C++ objects when they change (a new set, a
target changed by `set_trajectory`, a `bind`); each tick is then one call into C++ with (t, q,
v, warm start), and the Solution's fields come back (`solve` makes the Solution of them). The
model reaches C++ through Pinocchio's own serialization of the Python `pin.Model`: exactly the
same model.

The module is optional at import: robotd imports without it, and only a solve asked to be
native reports that it is missing (`NativeUnavailable`, one line saying how to rebuild or to
fall back to `control.solver: python`).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from robotd.core.checks import Check
from robotd.core.errors import UserError
from robotd.solver.rows import RowStack
from robotd.solver.tracks import registry
from robotd.solver.tracks.base import Track
from robotd.solver.tracks.contact import ContactTrack

if TYPE_CHECKING:
    from robotd.solver.solve import SolverParams, State, Workspace

try:
    # by name: the extension module has no source for the import graph to see, and a
    # `from robotd.solver import _native` would read there as an import of the package itself
    _native = importlib.import_module("robotd.solver._native")
    _IMPORT_ERROR: str | None = None
except ImportError as exc:  # not built, or built against another libpinocchio
    _native = None
    _IMPORT_ERROR = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


class NativeUnavailable(UserError):
    """`control.solver: native` without a loadable compiled core."""


def available() -> bool:
    return _native is not None


def require() -> None:
    """Raise NativeUnavailable (one line: why, how to rebuild, the fallback) unless the compiled
    core loads."""
    if _native is None:
        raise NativeUnavailable(
            f"control.solver: native, but the compiled solver core robotd.solver._native does not "
            f"load ({_IMPORT_ERROR}); rebuild it with `pip install -e .` in the source tree (needs "
            f"a C++17 compiler and CMake), or set control.solver: python")


def _same_fill(track: Track, kind: type) -> None:
    """A subclass that computes its rows its own way cannot be mirrored."""
    if type(track).fill is not kind.fill or type(track).target is not kind.target:
        raise TypeError(f"track {track.name!r}: {type(track).__name__} overrides how its rows "
                        f"are made; the native solver mirrors only robotd's own track kinds "
                        f"(use control.solver: python)")


def _set_common(out, track: Track) -> None:
    """What every track's twin has: name, level, weight, gains, flags, clip groups, rows."""
    out.name = track.name
    out.priority = getattr(_native.Priority, track.priority)
    out.weight = float(track.weight)
    out.kp, out.kd = float(track.gains.kp), float(track.gains.kd)
    out.balance = bool(track.balance)
    out.drift_scale = float(track.drift_scale)
    out.in_support = bool(track.in_support)
    out.max_error = float(track.max_error)
    out.set_clip_groups([(int(a), int(b), float(c)) for a, b, c in track.clip_groups()])
    if track.report_rows is not None:
        out.report_a, out.report_b = (int(x) for x in track.report_rows)
    out.constant_jacobian = bool(track.constant_jacobian)
    out.n_rows = int(track.n_rows)


def mirror(track: Track, nv: int):
    """The C++ twin of one track or contact (its target, gains, weight, clip groups): made by
    its kind's `NativeMirror` (`robotd.solver.tracks.registry`)."""
    kind = registry.kind_of(track)
    if kind is None or not hasattr(_native, kind.native.cls):
        raise TypeError(f"track {track.name!r}: the native solver has no {type(track).__name__} "
                        f"(use control.solver: python)")
    _same_fill(track, kind.track)
    out = kind.native.fill(track, _native, nv)
    _set_common(out, track)
    return out


def native_params(params: SolverParams):
    out = _native.SolverParams()
    for name in ("dt", "nullspace_damping", "sr_k0", "sr_w0", "consistency", "capture",
                 "capture_margin", "capture_target", "capture_gain", "zmp_margin", "ground_z",
                 "limit_iterations", "brake_acceleration", "max_acceleration", "limit_zone",
                 "limit_scale_min", "com_in_support"):
        setattr(out, name, getattr(params, name))
    out.has_max_tilt = params.max_tilt is not None
    out.max_tilt = 0.0 if params.max_tilt is None else float(params.max_tilt)
    out.fallback_scales = [float(s) for s in params.fallback_scales]
    return out


class NativeSolver:
    """The C++ solver of one workspace (its model and joints), and the mirror of the tracks and
    contacts it was last given."""

    def __init__(self, ws: Workspace):
        require()
        robot = ws.robot
        # Not the workspace itself (it holds this solver: no reference cycle, so the C++
        # objects go with the workspace instead of waiting for the cycle collector).
        self.nv = ws.nv
        self.kin = ws.kin
        model = _native.load_model(ws.model.saveToString())
        joints = _native.JointSet()
        joints.idx_q = ws.idx_q.tolist()
        joints.idx_v = ws.idx_v.tolist()
        joints.lower = ws.lower
        joints.upper = ws.upper
        joints.max_velocity = np.array([j.max_velocity for j in robot.joints], dtype=float)
        joints.names = list(ws.names)
        joints.free = bool(ws.free)
        joints.mass = float(ws.mass)
        self.core = _native.Solver(model, joints)
        self._key: tuple | None = None
        self._held: tuple = ()  # the mirrored objects: their ids stay unique while kept
        self._twins: dict[tuple, object] = {}  # (id, version…) → the C++ twin given last
        self._params: tuple | None = None

    def _key_of(self, tracks: Sequence[Track], contacts: Sequence[ContactTrack]) -> tuple:
        """What the mirror depends on: the contacts' and tracks' identities, the tracks'
        versions (a new target, a bind), their balance flags and what shapes a row stack."""
        return (tuple(map(id, contacts)),
                tuple([(id(t), t.version, t.balance) for t in tracks]),
                tuple(RowStack.signature_of(tracks)))

    def _set_problem(self, key: tuple, tracks: Sequence[Track],
                     contacts: Sequence[ContactTrack]) -> None:
        """Give the core these tracks and contacts. Only what changed since the last problem is
        mirrored again (a live target changes one track: its twin alone is rebuilt, not every
        track's and contact's); the rest keep their twins."""
        nv, before, twins = self.nv, self._twins, {}

        def twin(item: Track, version: tuple):
            k = (id(item), *version)
            out = before.get(k)
            twins[k] = out if out is not None else mirror(item, nv)
            return twins[k]

        native_contacts = [twin(c, ()) for c in contacts]
        native_tracks = [twin(t, (t.version, t.balance)) for t in tracks]
        self.core.set_problem(native_contacts, native_tracks)
        # the mirrored objects are held with their twins: their ids stay unique while kept
        self._key, self._held, self._twins = key, (list(tracks), list(contacts)), twins

    def solve(self, state: State, tracks: Sequence[Track], contacts: Sequence[ContactTrack],
              params: SolverParams) -> dict:
        """One tick: the fields of its `Solution`."""
        key = self._key_of(tracks, contacts)
        if key != self._key:
            self._set_problem(key, tracks, contacts)
        if self._params is None or self._params[0] is not params:
            self._params = (params, native_params(params))
        fields = self.core.solve(state.t, state.q, state.v, state.active, self._params[1])
        fields["failed"] = [Check(name) for name in fields["failed"]]
        self.kin.defer(state.q, state.v)  # readers after the tick see this state
        return fields


def forces(ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray,
           contacts: Sequence[ContactTrack]) -> tuple[np.ndarray, np.ndarray] | None:
    """`torques.generalized_forces` by the compiled core: (τ over all nv, the contacts' wrenches
    k×6), or None when the workspace has no native solver or its problem is not these contacts
    (the caller then uses the Python reference). After a native solve at (q, v) it reuses that
    tick's kinematics, contact Jacobians and, for the θ̈ the check saw, its RNEA."""
    solver = ws.native
    if solver is None or solver._key is None or \
            solver._key[0] != tuple(map(id, contacts)):
        return None
    return solver.core.forces(q, v, a)


def native_solve(ws: Workspace, state: State, tracks: Sequence[Track],
                 contacts: Sequence[ContactTrack], params: SolverParams) -> dict:
    """`solve` by the compiled core (one per workspace, made on first use): the fields of the
    tick's `Solution`."""
    solver = ws.native
    if solver is None:
        solver = ws.native = NativeSolver(ws)
    return solver.solve(state, tracks, contacts, params)
