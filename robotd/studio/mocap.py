"""What `robotd studio --mocap CLIP` draws and retargets: the interface a motion capture clip
offers the studio (`Mocap`), the scaled person's skeleton over the clip (`Skeleton`) and a
retargeted choreography (`Retargeted`).

The studio never reads or retargets a clip itself: `robotd.retarget` (a layer above the
studio) implements `Mocap` with its own reader, scaling and planner, and the `studio` command
hands one to the studio. Everything here is in SI units, in the robot's ground frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class MocapOptions:
    """How a clip is retargeted (`robotd retarget`'s options of the same names)."""

    start: float = 0.0  # s of the clip
    end: float | None = None  # s of the clip (None: its end)
    speed: float = 1.0  # the clip played this many times as fast
    kinematic: bool = False  # the person's own CoM, no planning
    mirror: bool = False  # left ↔ right
    solve: bool = True  # run the solver over the result for the report


@dataclass(frozen=True)
class ClipInfo:
    """A clip as the panel describes it."""

    name: str  # the file's name
    duration: float  # s
    frames: int
    frame_time: float  # s
    skeleton_map: str  # which map named the joints (a default's, or the map file)
    scale: float  # m of the robot per unit of the clip

    @property
    def rate(self) -> float:
        """Frames per second."""
        return 1.0 / self.frame_time


@dataclass(frozen=True)
class Skeleton:
    """The scaled person of a clip: every joint at every frame (`points`, frames × joints × 3,
    m in the robot's ground frame) at the clip's times `t` (s, frames), and its bones (B × 2
    joint indices: parent, child)."""

    t: np.ndarray
    points: np.ndarray
    bones: np.ndarray
    names: tuple[str, ...]

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def at(self, t: float) -> np.ndarray:
        """The joints (joints × 3) at clip time `t` (s; between frames: linear; clamped to the
        clip)."""
        t = min(max(float(t), float(self.t[0])), float(self.t[-1]))
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        span = float(self.t[i + 1] - self.t[i])
        w = 0.0 if span <= 0 else (t - float(self.t[i])) / span
        return (1.0 - w) * self.points[i] + w * self.points[i + 1]

    def segments(self, t: float) -> np.ndarray:
        """The bones at clip time `t` as line segments (B × 2 × 3)."""
        p = self.at(t)
        return np.stack([p[self.bones[:, 0]], p[self.bones[:, 1]]], axis=1)


@dataclass(frozen=True)
class Retargeted:
    """A clip retargeted: the choreography file's text, the report's summary lines, and which
    clip time each choreography time shows (`t` → `clip_t`, both s)."""

    name: str
    text: str
    summary: tuple[str, ...]
    t: np.ndarray
    clip_t: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def clip_time(self, t: float) -> float:
        """The clip time [s] the choreography shows at its time `t` (held before and after)."""
        return float(np.interp(t, self.t, self.clip_t))


class Mocap(Protocol):
    """A motion capture clip the studio draws and retargets (`robotd.retarget` implements it).

    `options` are the command line's; `skeleton` and `retarget` raise a one-line UserError for
    options the clip cannot take (a start after its end, a segment too long)."""

    info: ClipInfo
    options: MocapOptions

    def skeleton(self, options: MocapOptions) -> Skeleton: ...

    def retarget(self, options: MocapOptions, progress: Callable[[str], None]
                 ) -> Retargeted: ...
