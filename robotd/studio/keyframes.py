"""Keyframe authoring: the choreography being edited (a `ChoreographySpec`, the file's own
schema), capturing the live targets into it, editing keyframe times, and writing it as YAML that
`robotd generate` loads unchanged.

The YAML written names every key explicitly and writes every number with `repr` precision (as
JSON flow lists, which are YAML), so reading it back gives the same spec, and the same tracks.
"""

from __future__ import annotations

import copy
import json
import os
import tempfile
from dataclasses import fields
from pathlib import Path

import numpy as np
import pinocchio as pin

from robotd.choreography import Choreography, load_choreography
from robotd.choreography.schema import ChoreographySpec, TrackSpec
from robotd.core.errors import UserError
from robotd.core.validation import INVALID, parse
from robotd.core.yamlio import load_yaml
from robotd.model.robot import Robot
from robotd.motion.motion import Motion
from robotd.solver import SolverParams
from robotd.solver.tracks import Track, registry

_TIME_DIGITS = 6  # keyframe times captured are rounded to µs (what a person types)


def read_spec(path: str | Path) -> ChoreographySpec:
    """The spec of a choreography file (ConfigError with every problem)."""
    src = load_yaml(path)
    spec = parse(ChoreographySpec, src.data, (), src)
    src.raise_if_problems()
    assert spec is not INVALID
    return spec


def spec_from_text(text: str) -> ChoreographySpec:
    """The spec of a choreography file's text (a retargeted clip's; ConfigError with every
    problem)."""
    fd, tmp = tempfile.mkstemp(prefix=".studio.", suffix=".yaml")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        return read_spec(tmp)
    finally:
        Path(tmp).unlink(missing_ok=True)


def default_spec(robot: Robot, name: str = "studio") -> ChoreographySpec:
    """A choreography to start authoring from: a relative position track on every configured
    frame that is not a contact's (hands, head), held where it starts."""
    contact_frames = {c.frame for c in robot.contacts}
    tracks = {}
    for fname in (robot.config.frames or {}):
        if fname in contact_frames:
            continue
        tracks[fname] = TrackSpec(keyframes=[(0.0, [0.0, 0.0, 0.0])], target=fname,
                                  kind="position", priority="low", weight=1.0, gains=None,
                                  values="relative", interpolation="quintic")
    return ChoreographySpec(name=name, duration=None, hold=1.0, balance=True, tracks=tracks,
                            contacts=[])


# --- YAML -------------------------------------------------------------------------------------
def _j(x: object) -> str:
    """A value as JSON (a YAML flow scalar or list); floats at full precision."""
    return json.dumps(x, allow_nan=False)


def _gains_yaml(g: object) -> str:
    return "{" + ", ".join(f"{f.name}: {_j(getattr(g, f.name))}" for f in fields(g)) + "}"


def to_yaml(spec: ChoreographySpec) -> str:
    """The spec as a choreography file."""
    out = ["# written by robotd studio (keyframes captured from the live targets)"]
    if spec.name is not None:
        out.append(f"name: {_j(spec.name)}")
    if spec.duration is not None:
        out.append(f"duration: {_j(spec.duration)}")
    out.append(f"hold: {_j(spec.hold)}")
    out.append(f"balance: {_j(spec.balance)}")
    out.append("tracks:" + ("" if spec.tracks else " {}"))
    for name, ts in spec.tracks.items():
        out.append(f"  {_j(name)}:")
        if ts.target is not None:
            out.append(f"    target: {_j(ts.target)}")
        for key in ("kind", "priority", "weight", "values", "interpolation"):
            out.append(f"    {key}: {_j(getattr(ts, key))}")
        if ts.gains is not None:
            out.append(f"    gains: {_gains_yaml(ts.gains)}")
        if ts.axis is not None:  # direction tracks
            out.append(f"    axis: {_j(list(ts.axis))}")
        if ts.normal:
            out.append("    normal: true")
        if ts.axes is not None:  # orientation tracks holding some axes
            out.append(f"    axes: {_j(list(ts.axes))}")
        out.append("    keyframes:")
        for t, value in ts.keyframes:
            out.append(f"      - [{_j(t)}, {_j(value)}]")
    if spec.contacts:
        out.append("contacts:")
        for ev in spec.contacts:
            out.append(f"  - {{t: {_j(ev.t)}, contact: {_j(ev.contact)}, "
                       f"active: {_j(ev.active)}}}")
    return "\n".join(out) + "\n"


def save(spec: ChoreographySpec, path: str | Path, robot: Robot) -> Choreography:
    """Write the spec to `path` (atomically: a temporary file renamed over it) after checking
    that it loads against `robot`; returns the choreography loaded from the written file."""
    path = Path(path)
    text = to_yaml(spec)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise UserError(f"{path}: no such directory {str(directory)!r}")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".yaml", dir=directory)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        choreography = load_choreography(tmp, robot)  # refuses what generate would refuse
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    choreography.path = path
    if spec.name is None:
        choreography.name = path.stem
    return choreography


def build(spec: ChoreographySpec, robot: Robot, directory: str | Path | None = None
          ) -> Choreography:
    """The choreography of a spec, loaded as `generate` would load it from its file."""
    fd, tmp = tempfile.mkstemp(prefix=".studio.", suffix=".yaml", dir=directory)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(to_yaml(spec))
        choreography = load_choreography(tmp, robot)
    finally:
        Path(tmp).unlink(missing_ok=True)
    if spec.name is None:
        choreography.name = "studio"
    return choreography


# --- editing ----------------------------------------------------------------------------------
def file_value(ts: TrackSpec, value: np.ndarray) -> list[float] | dict[str, float]:
    """A track's target in trajectory coordinates (what `Motion.set_target` takes) as a
    keyframe value of the file, as its kind writes it (`TrackKind`): rotation vectors as roll,
    pitch, yaw; per-joint values by joint."""
    v = [float(x) for x in np.asarray(value, dtype=float).reshape(-1)]
    kind = registry.get(ts.kind)
    if kind is None:
        return v
    if kind.dim is None:
        joints = list(ts.keyframes[0][1])
        return dict(zip(joints, v, strict=True))
    if kind.rpy is not None:
        a, b = kind.rpy
        v[a:b] = [float(x) for x in pin.rpy.matrixToRpy(pin.exp3(np.array(v[a:b])))]
    return v


def _same_kind(tr: Track, ts: TrackSpec) -> bool:
    """Whether the motion's track of a spec's name can be captured into it: not a per-joint
    track (the balance posture) into a track of another kind."""
    kind = registry.kind_of(tr)
    return kind is None or kind.dim is not None or kind.name == ts.kind


def _insert(ts: TrackSpec, t: float, value: object) -> None:
    frames = [kf for kf in ts.keyframes if abs(kf[0] - t) > 1e-9]
    frames.append((t, value))
    frames.sort(key=lambda kf: kf[0])
    ts.keyframes = frames


def capture(spec: ChoreographySpec, motion: Motion, t: float) -> tuple[ChoreographySpec, list[str]]:
    """A copy of `spec` with a keyframe at time `t` on every track of the spec, holding the
    live motion's target of that track now (a keyframe already at `t` is replaced); the names of
    the tracks captured."""
    values = {}
    for name in spec.tracks:
        try:
            tr = motion.track(name)
        except StopIteration:
            continue
        if not _same_kind(tr, spec.tracks[name]):
            continue
        values[name] = np.array(tr.trajectory.sample(motion.t).value, dtype=float)
    return capture_values(spec, values, t)


def capture_values(spec: ChoreographySpec, values: dict[str, np.ndarray], t: float
                   ) -> tuple[ChoreographySpec, list[str]]:
    """A copy of `spec` with a keyframe at time `t` on every track of the spec that `values`
    (track → target in trajectory coordinates, what `target` takes) has (a keyframe already at
    `t` is replaced); the names of the tracks captured."""
    if not t >= 0.0:  # (NaN too)
        raise UserError(f"capture: t = {t:g} s; allowed: t ≥ 0 s")
    t = round(float(t), _TIME_DIGITS)
    out = copy.deepcopy(spec)
    names = []
    for name, ts in out.tracks.items():
        if name in values:
            _insert(ts, t, file_value(ts, values[name]))
            names.append(name)
    return out, names


def pose_values(spec: ChoreographySpec, robot: Robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """Each track's target that holds configuration `q` (a taught pose): the tracks' own values
    at `q` (forward kinematics of the tracked frames, the CoM, the joints), relative values as
    offsets from where `robotd generate` binds them (the choreography's start pose)."""
    choreography = build(spec, robot)
    motion = Motion(robot, choreography, SolverParams.from_robot(robot, None))  # bound at start
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.model.nq,) or not np.all(np.isfinite(q)):
        raise UserError(f"capture: a pose of {robot.model.nq} finite numbers (got {q.shape})")
    kin = motion.ws.kin.update(q, np.zeros(robot.model.nv))
    return {tr.name: tr.value_now(kin) for tr in motion.tracks
            if tr.name in spec.tracks and _same_kind(tr, spec.tracks[tr.name])}


def capture_pose(spec: ChoreographySpec, robot: Robot, q: np.ndarray, t: float
                 ) -> tuple[ChoreographySpec, list[str]]:
    """A copy of `spec` with a keyframe at `t` on every track, holding the pose `q` (teach by
    hand: the servos' present angles); the names of the tracks captured."""
    return capture_values(spec, pose_values(spec, robot, q), t)


def keyframe_list(spec: ChoreographySpec) -> list[tuple[str, int, float]]:
    """(track, index, t) of every keyframe, by time."""
    rows = [(name, i, float(kf[0])) for name, ts in spec.tracks.items()
            for i, kf in enumerate(ts.keyframes)]
    return sorted(rows, key=lambda r: (r[2], r[0]))


def move_keyframe(spec: ChoreographySpec, track: str, index: int, t: float) -> ChoreographySpec:
    """A copy with keyframe `index` of `track` at time `t`; refused (UserError, one line) when
    the track's times would no longer increase."""
    if track not in spec.tracks:
        raise UserError(f"keyframe: no track {track!r} (tracks: {', '.join(spec.tracks)})")
    frames = spec.tracks[track].keyframes
    if not 0 <= index < len(frames):
        raise UserError(f"keyframe: {track} has keyframes 0..{len(frames) - 1} (got {index})")
    t = round(float(t), _TIME_DIGITS)
    lo = frames[index - 1][0] if index > 0 else None
    hi = frames[index + 1][0] if index + 1 < len(frames) else None
    if t < 0 or (lo is not None and t <= lo) or (hi is not None and t >= hi):
        allowed = f"more than {lo:g} s" if lo is not None else "at least 0 s"
        if hi is not None:
            allowed += f" and less than {hi:g} s"
        raise UserError(f"keyframe: {track}[{index}] at t = {t:g} s; allowed: {allowed} "
                        "(keyframe times increase)")
    out = copy.deepcopy(spec)
    kfs = out.tracks[track].keyframes
    kfs[index] = (t, kfs[index][1])
    return out


def delete_keyframe(spec: ChoreographySpec, track: str, index: int) -> ChoreographySpec:
    """A copy without keyframe `index` of `track` (a track keeps at least one)."""
    frames = spec.tracks[track].keyframes if track in spec.tracks else []
    if len(frames) <= 1 or not 0 <= index < len(frames):
        raise UserError(f"keyframe: {track}[{index}] cannot be deleted (a track keeps at least "
                        "one keyframe)")
    out = copy.deepcopy(spec)
    del out.tracks[track].keyframes[index]
    return out


__all__ = ["capture", "capture_pose", "capture_values", "default_spec", "delete_keyframe",
           "keyframe_list", "move_keyframe", "pose_values", "read_spec", "save", "spec_from_text",
           "to_yaml"]
