"""The loop's clock: the monotonic wall clock, or a virtual one for simulation faster than real
time (the loop is the same code either way)."""

from __future__ import annotations

import time

SPIN = 0.0003  # s before a deadline spent spinning instead of sleeping


class Clock:
    """Monotonic time; waiting sleeps, then spins the last fraction of a millisecond."""

    virtual = False

    def now(self) -> float:
        return time.monotonic()

    def wait_until(self, deadline: float) -> None:
        now = time.monotonic()
        if now < deadline - SPIN:
            time.sleep(deadline - SPIN - now)
        while time.monotonic() < deadline:
            pass


class VirtualClock(Clock):
    """Time that passes only when the loop waits: each tick takes no time at all, so a simulated
    run goes as fast as the machine computes it and never overruns."""

    virtual = True

    def __init__(self, start: float = 0.0):
        self.t = start

    def now(self) -> float:
        return self.t

    def wait_until(self, deadline: float) -> None:
        self.t = max(self.t, deadline)
