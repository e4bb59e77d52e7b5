"""The clip segment a retarget takes (`--start`, `--end`, `--speed`), checked: by itself (before
the clip is read) and against the clip. `robotd retarget`, `robotd studio --mocap` and the
studio's panel say the same one line for the same mistake."""

from __future__ import annotations

import math

from robotd.core.bounds import LIMITS
from robotd.core.errors import UserError
from robotd.retarget.bvh import Clip


def check_segment(start: float, end: float | None, speed: float) -> None:
    """The clip segment's options (`--start`, `--end`, `--speed`) in range, else one UserError
    line (`robotd retarget`, and `robotd studio --mocap` and its panel)."""
    for name, v in (("start", start), ("end", end), ("speed", speed)):
        if v is not None and not math.isfinite(v):
            raise UserError(f"--{name}: not a finite number (got {v})")
    if start < 0:
        raise UserError(f"--start: negative (got {start:g}, expected ≥ 0 s)")
    if end is not None and end <= start:
        raise UserError(f"--end: not after --start (got {end:g}, expected > {start:g} s)")
    if not 0.05 <= speed <= 20:
        raise UserError(f"--speed: out of range (got {speed:g}, expected 0.05 to 20)")


def segment_end(clip: Clip, start: float, end: float | None, speed: float) -> float:
    """The clip segment's end [s] (`end`, None: the clip's), checked against the clip and
    limits.mocap_seconds (one UserError line)."""
    end = clip.duration if end is None else min(end, clip.duration)
    if start >= clip.duration:
        raise UserError(f"--start: after the clip's end (got {start:g} s, expected < "
                        f"{clip.duration:g} s)")
    length = (end - start) / speed
    if length > LIMITS.mocap_seconds:
        raise UserError(f"{clip.path}: clip segment too long (got {length:g} s after --start, "
                        f"--end and --speed, expected at most {LIMITS.mocap_seconds:g} s: "
                        "limits.mocap_seconds; retarget it in parts with --start/--end)")
    return end
