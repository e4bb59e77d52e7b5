"""Timed commands: a `load`, `pause` or `resume` given `at` (a time of the daemon's clock;
robotctl fleet's one start time for every robot) begins on the tick whose deadline is `at`.

When such a command is armed, the loop shifts the phase of its ticks once (one tick interval
longer or shorter by at most half a period), so that a deadline falls on `at` itself: two daemons
given the same instant then write their first goals of it together, not up to a period apart.
Only one timed command waits at a time; any other command that moves or stops the robot, a
fault and the stop cancel it (logged).

Leaf module: imports nothing of robotd.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

# Deadlines computed by repeated addition of the period reach `at` within rounding; a tick whose
# deadline is this close to `at` is the tick at `at`.
SAME_TICK = 1e-6  # s


@dataclass
class Timed:
    """A command armed for `at`."""

    name: str  # load, pause or resume
    at: float  # the daemon's clock, s
    what: str  # for the logs and the status: "load op3_reach.yaml"
    motion: Any = None  # load: the ready Motion swapped in at `at`
    rebased: bool = False  # load: already taken over from the running motion (`ahead`)


def aligned_deadline(next_deadline: float, at: float, period: float) -> float:
    """The next deadline moved by at most half a period so that a whole number of periods after
    it falls on `at`. A deadline already past `at` (the loop overran beyond it) is kept: the
    command begins on that tick, late."""
    if at < next_deadline:
        return next_deadline
    return at - math.floor((at - next_deadline) / period + 0.5) * period


def next_is_due(deadline: float, period: float, timed: Timed | None) -> bool:
    """Whether the tick after the one at `deadline` is `timed`'s: a load's motion is then made
    ready at the end of this tick (`Motion.rebase` on the state the next tick starts from, and a
    first solve), so that the tick at `at` only swaps it in and steps it."""
    return (timed is not None and timed.name == "load" and not timed.rebased
            and deadline + period >= timed.at - SAME_TICK)


def due(deadline: float, timed: Timed | None) -> bool:
    """Whether the tick at `deadline` is the one (or, after an overrun, past the one) at which
    `timed` begins."""
    return timed is not None and deadline >= timed.at - SAME_TICK
