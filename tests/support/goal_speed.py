"""How fast a stream of goals moved, as the servos received it (the mock's trace times).

A daemon that was held up for a tick makes up for it on the next one (it keeps the clock's pace:
the ramp or the follower goes on at its speed for the time that passed), so a single write may
carry two periods' worth of motion. Judged per write against one period, that reads as a jump;
judged against the time that passed, it is the same speed. The times are the mock's, which reads
a late write late: a window of two writes holds both the late one and the one after it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def fastest(times: Sequence[float], goals: Sequence[Sequence[float]], period: float) -> float:
    """The largest |goal change| per second over any two consecutive steps (three writes), per
    column, with the time between them taken as at least two periods; `goals`: one row per
    write, one column per servo (any unit: the result is that unit per second). A period is
    added to each window's time: the mock takes a write's time when it reads it, which lags the
    daemon's tick on a busy machine (by more than half a period, seen with the suite's files run
    two at a time beside it). At a 2 rad/s ramp and 5 ms ticks a goal stepping 40 mrad more than
    the ramp in one write still reads 4 rad/s."""
    t = np.asarray(times, dtype=float)
    g = np.asarray(goals, dtype=float).reshape(len(t), -1)
    if len(t) < 3:
        return 0.0
    moved = np.abs(g[2:] - g[:-2])
    elapsed = np.maximum(t[2:] - t[:-2], 2 * period) + period
    return float((moved / elapsed[:, None]).max())

