"""Load and validate a choreography against a robot; build its tracks."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pinocchio as pin

from robotd.choreography.schema import ChoreographySpec, TrackSpec
from robotd.config.schema import GainSpec
from robotd.core.bounds import LIMITS
from robotd.core.geometry import convex_hull
from robotd.core.names import did_you_mean, expected_name
from robotd.core.numbers import finite_number
from robotd.core.validation import INVALID, key_names, parse
from robotd.core.yamlio import Kind, Source, load_yaml
from robotd.model.robot import Joint, Robot, frame_names, sole_corners
from robotd.solver.consistency import signed_margin
from robotd.solver.tracks import Gains, Track, registry
from robotd.solver.tracks.kind import Section, TrackKind
from robotd.solver.trajectory import Trajectory

_SCHEMA_KEYS = key_names(ChoreographySpec)
# The kind-specific keys of a track: what "only a … track" does with one (TrackKind.options).
_OPTIONS = {"axis": "takes an axis", "normal": "is held normal", "axes": "takes axes"}
_NOT_GIVEN = {f.name: f.default for f in fields(TrackSpec) if f.name in _OPTIONS}


@dataclass
class ContactEvent:
    t: float
    contact: str
    active: bool


@dataclass
class Choreography:
    name: str
    duration: float
    tracks: list[Track]
    events: list[ContactEvent] = field(default_factory=list)
    balance: bool = True
    path: Path | None = None


def load_choreography(path: str | Path, robot: Robot, *, echo: bool = True) -> Choreography:
    """Parse, check against `robot` and build. Raises ConfigError with every problem.

    Sizes and times are bounded by `robotd.core.bounds` (file size, YAML nodes, keyframes, tracks,
    events, seconds) before anything is built. `echo=False` (a file named by a socket client): no
    error message shows text from the file, only FILE:LINE, the key path and what is allowed."""
    src = load_yaml(path, echo=echo, schema_keys=_SCHEMA_KEYS)
    ch = parse(ChoreographySpec, src.data, (), src)
    if ch is INVALID:
        src.raise_if_problems()
    total = sum(len(ts.keyframes or ()) for ts in ch.tracks.values())
    if total > LIMITS.keyframes_total:
        src.problem(("tracks",), "too many keyframes in all tracks together",
                    Kind(text=f"{total} keyframes"),
                    f"at most {LIMITS.keyframes_total}: limits.keyframes_total")
        src.raise_if_problems()
    tracks = []
    for name, ts in ch.tracks.items():
        track = _build_track(robot, name, ts, ("tracks", name), src)
        if track is not None:
            tracks.append(track)
    contact_names = {c.name for c in robot.contacts}
    events = []
    for i, ev in enumerate(ch.contacts):
        if ev.contact is not None and ev.contact not in contact_names:
            src.problem(("contacts", i, "contact"), "no such contact in the robot config",
                        ev.contact, "one of " + ", ".join(sorted(contact_names))
                        + did_you_mean(ev.contact, sorted(contact_names)))
        elif ev.t is not None and ev.active is not None:
            events.append(ContactEvent(ev.t, ev.contact, ev.active))
    _check_high_com(robot, ch, tracks, events, src)
    src.raise_if_problems()
    end = max([t.trajectory.end for t in tracks] + [e.t for e in events] + [0.0])
    duration = ch.duration if ch.duration is not None else end + ch.hold
    if duration > LIMITS.choreography_seconds:
        src.problem(("hold",), "choreography too long"
                    + (f": last keyframe or event at {end:g} s + hold {ch.hold:g} s"
                       if src.echo else ""),
                    expected=f"at most {LIMITS.choreography_seconds:g} s in all: "
                             "limits.choreography_seconds")
        src.raise_if_problems()
    return Choreography(ch.name or Path(path).stem, duration, tracks,
                        sorted(events, key=lambda e: e.t), ch.balance, Path(path))


def _check_high_com(robot: Robot, ch: ChoreographySpec, tracks: list[Track],
                    events: list[ContactEvent], src: Source) -> None:
    """A `high` CoM track is met exactly, so a keyframe whose horizontal CoM lies outside the
    support polygon can never be physical (a CoM at rest is over its ZMP, and the ZMP is on the
    soles): refused. The polygon is that of the contacts active at the keyframe's time, as they
    stand at the start pose (relative values from the CoM there); a keyframe while a contact
    made during the choreography is active is not judged (where that foot lands is not known
    yet). Fixed-base robots have no support to check."""
    if robot.fixed_base:
        return
    highs = [(name, ts) for name, ts in ch.tracks.items()
             if ts.keyframes is not None and _in_support(ts.kind)
             and ts.priority == "high"]
    built = {t.name: t for t in tracks}
    if not highs:
        return
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    com0 = pin.centerOfMass(robot.model, data, robot.q0)
    corners = {c.name: sole_corners(data, c)[:, :2] for c in robot.contacts}
    ordered = sorted(events, key=lambda e: e.t)
    for name, ts in highs:
        track = built.get(name)
        if track is None:
            continue
        for i, (t, _) in enumerate(ts.keyframes):
            active = {c.name for c in robot.contacts if c.active}
            made_later = False
            for ev in ordered:
                if ev.t > t + 1e-12:
                    break
                if ev.active:
                    active.add(ev.contact)
                    made_later = True
                else:
                    active.discard(ev.contact)
            if made_later or not active:
                continue
            value = np.asarray(track.trajectory.values[i], dtype=float)[:2]
            xy = value + (com0[:2] if track.relative else 0.0)
            poly = convex_hull(np.vstack([corners[c] for c in sorted(active)]))
            margin = signed_margin(poly, xy)
            if margin < 0:
                src.problem(("tracks", name, "keyframes", i, 1),
                            "a high-priority CoM target outside the support polygon can never "
                            "be met" + (f": it puts the CoM at ({xy[0]:.3f}, {xy[1]:.3f}) m, "
                                        f"{-1e3 * margin:.0f} mm outside the soles"
                                        if src.echo else ""),
                            expected="a CoM over the soles, or priority: low (it then gives way "
                                     "to balance)")
                break


def _in_support(name: str) -> bool:
    """Whether a kind's horizontal targets must lie over the support (the CoM's)."""
    kind = registry.get(name)
    return kind is not None and kind.track.in_support


def _gains(robot: Robot, kind: TrackKind, ts: TrackSpec) -> Gains:
    default: GainSpec = getattr(robot.config.control.gains, kind.gains)
    chosen = ts.gains if ts.gains is not None and ts.gains.kp is not None else default
    return Gains(chosen.kp, chosen.kd)


def _time_ok(t: float, times: list[float], kp: tuple, src: Source) -> bool:
    ok = True
    if times and t <= times[-1]:
        src.problem(kp + (0,), "keyframe times must increase", t,
                    f"a time > {times[-1]:g} s" if src.echo else "a later time than the last")
        ok = False
    if t < 0:
        src.problem(kp + (0,), "negative time", t, "t ≥ 0 s")
        ok = False
    if t > LIMITS.choreography_seconds:
        src.problem(kp + (0,), "keyframe time too late", t,
                    f"t ≤ {LIMITS.choreography_seconds:g} s: limits.choreography_seconds")
        ok = False
    return ok


def _joint_row(value: object, joints: list[str] | None, ts: TrackSpec, kp: tuple, src: Source,
               known: dict[str, Joint]) -> tuple[list[str] | None, list[float] | None]:
    """A per-joint keyframe value ({joint: angle}): (the track's joints, the angles or None)."""
    if not isinstance(value, dict):
        src.problem(kp + (1,), "wrong type", value, "a mapping {joint: angle}")
        return joints, None
    if not value:
        src.problem(kp + (1,), "names no joint", value, "a mapping {joint: angle} of at least "
                    "one joint")
        return joints, None
    if joints is None:
        joints = list(value)
    elif set(value) != set(joints):
        src.problem(kp + (1,), f"every {ts.kind} keyframe must name the same joints",
                    list(value), ", ".join(joints))
        return joints, None
    ok, row = True, []
    for jn in joints:
        angle = value[jn]
        if jn not in known:
            src.problem(kp + (1, jn), "not an actuated joint", jn,
                        expected_name("a joint of the robot", jn, known))
            ok = False
        elif not finite_number(angle):
            src.problem(kp + (1, jn), "wrong type", angle, "a finite angle in rad")
            ok = False
        elif ts.values == "absolute" and not known[jn].lower <= angle <= known[jn].upper:
            src.problem(kp + (1, jn), "outside the joint's range", angle,
                        f"within [{known[jn].lower:g}, {known[jn].upper:g}] rad")
            ok = False
        row.append(float(angle) if isinstance(angle, int | float) else 0.0)
    return joints, row if ok else None


def _vector_row(value: object, kind: TrackKind, kp: tuple, src: Source) -> list[float] | None:
    dim = kind.dim
    if not (isinstance(value, list) and len(value) == dim and all(
            finite_number(x) and abs(x) < 1e3 for x in value)):
        src.problem(kp + (1,), "wrong value", value, f"a list of {dim} finite numbers "
                    f"for a {kind.name} track")
        return None
    return [float(x) for x in value]


def _keyframes(ts: TrackSpec, path: tuple, src: Source, kind: TrackKind,
               robot: Robot) -> tuple[np.ndarray, np.ndarray, list[str]] | None:
    """(times, values, the joints of a per-joint kind) of a track's keyframes, or None."""
    times: list[float] = []
    values: list[list[float]] = []
    joints: list[str] | None = None
    known = {j.name: j for j in robot.joints}
    ok = True
    for i, (t, value) in enumerate(ts.keyframes):
        kp = path + ("keyframes", i)
        ok &= _time_ok(t, times, kp, src)
        times.append(t)
        if kind.dim is None:
            joints, row = _joint_row(value, joints, ts, kp, src, known)
        else:
            row = _vector_row(value, kind, kp, src)
        if row is None:
            ok = False
            continue
        values.append(row)
    if not ok:
        return None
    return np.array(times), np.array(values), joints or []


def _target_frame(robot: Robot, kind: TrackKind, ts: TrackSpec, path: tuple, src: Source
                  ) -> int | None:
    """The `target` frame's id (-1: the kind takes none), or None after a problem."""
    if kind.target == "frame":
        if ts.target is None:
            src.problem(path + ("target",), "missing required key",
                        expected=f"a frame name for a {kind.name} track")
            return None
        fid = robot.frame_id(ts.target)
        if fid < 0:
            src.problem(path + ("target",), "no such frame", ts.target,
                        expected_name("a link or a frame defined in the robot config", ts.target,
                                      frame_names(robot.model)))
            return None
        return fid
    if ts.target is not None and not (kind.target == "com" and ts.target == "com"):
        src.problem(path + ("target",), f"a {kind.name} track takes no target frame", ts.target,
                    "no `target` (or `com`)")
        return None
    return -1


def _a(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def _option_ok(kind: TrackKind, key: str, ts: TrackSpec, path: tuple, src: Source) -> bool:
    """A kind-specific key (`_OPTIONS`): given only to a kind that takes it, with a value that
    makes sense."""
    value = getattr(ts, key)
    if value == _NOT_GIVEN[key]:
        return True
    shown = list(value) if isinstance(value, tuple | list) else value
    if key not in kind.options:
        owners = [k.name for k in registry.kinds() if key in k.options and k.build is not None]
        src.problem(path + (key,), f"only {_a(' or '.join(owners))} track {_OPTIONS[key]} "
                    f"(this is a {kind.name} track)", shown,
                    f"no `{key}`, or kind: {' or '.join(owners)}")
        return False
    if key == "axis" and not float(np.linalg.norm(value)) > 1e-9:
        src.problem(path + (key,), "a zero axis", shown, "a direction in the frame, e.g. [1, 0, 0]")
        return False
    if key == "axes" and len(set(value)) != len(value):
        src.problem(path + (key,), "an axis named twice", shown, "each of x, y, z at most once")
        return False
    return True


def _rotation_vectors(kind: TrackKind, values: np.ndarray) -> np.ndarray:
    """The values with the kind's roll, pitch, yaw columns as rotation vectors."""
    if kind.rpy is None:
        return values
    a, b = kind.rpy
    values = values.copy()
    values[:, a:b] = np.array([pin.log3(pin.rpy.rpyToMatrix(*row)) for row in values[:, a:b]])
    return values


def _build_track(robot: Robot, name: str, ts: TrackSpec, path: tuple, src: Source
                 ) -> Track | None:
    """The track of one checked section, built by its kind (None after a problem)."""
    kind = registry.get(ts.kind)
    if ts.keyframes is None or kind is None or kind.build is None:
        return None
    fid = _target_frame(robot, kind, ts, path, src)
    if fid is None or not all(_option_ok(kind, key, ts, path, src) for key in _OPTIONS):
        return None
    parsed = _keyframes(ts, path, src, kind, robot)
    if parsed is None:
        return None
    times, values, joints = parsed
    by_name = {j.name: j for j in robot.joints}
    common = dict(priority=ts.priority, weight=ts.weight, gains=_gains(robot, kind, ts),
                  relative=ts.values == "relative")
    return kind.build(Section(name, Trajectory(times, _rotation_vectors(kind, values),
                                               ts.interpolation),
                              fid, tuple(by_name[j] for j in joints), robot.model.nv,
                              {key: getattr(ts, key) for key in kind.options}, common))
