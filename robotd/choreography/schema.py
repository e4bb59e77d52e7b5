"""The choreography file: named tracks with keyframes, and a contact schedule."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from robotd.config.schema import GainSpec
from robotd.core.bounds import LIMITS
from robotd.core.validation import Choice, spec
from robotd.solver.tracks import registry

_SECONDS = LIMITS.choreography_seconds



class Kind(Choice):
    """A track's `kind`: one of the kinds registered (robotd.solver.tracks.registry)."""

    @classmethod
    def allowed(cls) -> tuple[str, ...]:
        return registry.choreography_names()


@dataclass
class TrackSpec:
    keyframes: list[tuple[float, Any]] = spec(
        doc="[t, value] pairs, t in s strictly increasing; value by kind: position/com "
            "[x, y, z] m, com_xy [x, y] m, orientation [roll, pitch, yaw] rad, pose "
            "[x, y, z, roll, pitch, yaw], direction [x, y, z] (a world direction, normalised), "
            "posture {joint: angle} rad", min_len=1,
        max_len=LIMITS.keyframes_per_track, max_len_name="keyframes_per_track")
    target: str | None = spec(None, doc="frame name (position/orientation/pose/direction "
                                        "tracks)")
    kind: Kind = spec("position", doc="what the track moves (direction: one axis of the frame "
                                      "held along a world direction, the rotation about it "
                                      "free)")
    axis: tuple[float, float, float] | None = spec(
        None, ge=-1e3, le=1e3, doc="direction tracks: the frame's axis that is held (in the "
                                   "frame; default [0, 0, 1])")
    normal: bool = spec(False, doc="direction tracks: hold the axis normal to the target "
                                   "direction (free to turn in that plane: e.g. [0, 0, 1] keeps "
                                   "it level), not along it")
    axes: list[Literal["x", "y", "z"]] | None = spec(
        None, min_len=1, max_len=3, doc="orientation tracks: hold only these world axes' "
                                        "components of the orientation (e.g. [x, y]: roll and "
                                        "pitch held, yaw free; default all three)")
    priority: Literal["high", "low", "posture"] = spec(
        "low", doc="high: met exactly; low: best effort (SR-inverse); posture: the level beneath")
    weight: float = spec(1.0, gt=0, le=1e3, doc="row weight within its priority level")
    gains: GainSpec | None = spec(None, doc="feedback gains (default: the config's control.gains "
                                            "track / com / posture)")
    values: Literal["relative", "absolute"] = spec(
        "relative", doc="relative: offsets from the value at the start (orientation: a rotation "
                        "applied in world axes); absolute: world-frame values")
    interpolation: Literal["quintic", "spline"] = spec(
        "quintic", doc="quintic: minimum-jerk blend between keyframes (rest at each); spline: "
                       "quintic B-spline through all keyframes (rest only at the ends)")


@dataclass
class ContactEventSpec:
    t: float = spec(doc="time of the event", unit="s", ge=0, le=_SECONDS)
    contact: str = spec(doc="contact name from the robot config")
    active: bool = spec(doc="true: the contact becomes active (held where it is; a sole within "
                             "2 cm of the floor is set down on it, level); false: released")


@dataclass
class ChoreographySpec:
    name: str | None = spec(None, doc="choreography name (default: the file name)")
    duration: float | None = spec(None, unit="s", gt=0, le=_SECONDS,
                                  doc="length (default: last keyframe + hold)")
    hold: float = spec(1.0, unit="s", ge=0, le=_SECONDS, doc="hold after the last keyframe")
    balance: bool = spec(True, doc="add the default balance tracks (horizontal CoM held, posture "
                                   "toward nominal) unless the file gives its own")
    tracks: dict[str, TrackSpec] = spec(doc="tracks by name", factory=dict, max_len=LIMITS.tracks,
                                        max_len_name="tracks")
    contacts: list[ContactEventSpec] = spec(doc="contact schedule (default: the config's active "
                                                "contacts throughout)", factory=list,
                                           max_len=LIMITS.contact_events,
                                           max_len_name="contact_events")
