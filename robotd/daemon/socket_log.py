"""What the control socket logs of its clients' and its own errors: client errors at most once
per `client_error_log_seconds` with a count; internal errors once per place with their
traceback, then as one throttled line."""

from __future__ import annotations

import logging
import sys
import traceback
from collections.abc import Callable

from robotd.protocol.throttle import SOCKET_LOG, Throttled


class SocketLog:
    """The throttled log lines of one control socket (`interval` s apart, on `clock`)."""

    def __init__(self, interval: float, clock: Callable[[], float]):
        self.client = Throttled(logging.INFO, interval, clock)  # refusals, connections refused
        self.fds = Throttled(logging.WARNING, interval, clock)  # out of file descriptors
        self._repeat = Throttled(logging.ERROR, interval, clock)  # an internal error again
        self._seen: set[tuple[str, str, int]] = set()

    def client_error(self, message: str) -> None:
        """A request refused (the client's fault)."""
        self.client(f"socket: refused a request: {message}")

    def internal(self, what: str) -> None:
        """Log the exception being handled: with its traceback the first time it comes from a
        place, as one throttled line after that."""
        exc = sys.exc_info()[1]
        frames = traceback.extract_tb(exc.__traceback__) if exc is not None else []
        where = (type(exc).__name__, frames[-1].filename if frames else "?",
                 frames[-1].lineno or 0 if frames else 0)
        if where not in self._seen:
            self._seen.add(where)
            SOCKET_LOG.exception("socket: internal error in %s", what)
        else:
            self._repeat(f"socket: internal error in {what} again: {type(exc).__name__}: {exc}")


class TargetLines:
    """The `target` commands' log lines, per sender (its client name and process): the first
    one, then at most one per `interval` s, with the count held back since. A node streaming
    poses logs a line a while, whether it sends each target on a connection of its own or all
    on one. A count still held when its sender goes quiet is logged by `flush`."""

    def __init__(self, interval: float, clock: Callable[[], float], senders: int = 64):
        self.interval, self.clock, self.senders = interval, clock, senders
        self._next: dict[str, tuple[float, int]] = {}  # sender → (next line from, held back)

    def take(self, who: str) -> int | None:
        """None: this target's line is held back; else the count held back before it."""
        now = self.clock()
        at, held = self._next.get(who, (-float("inf"), 0))
        if now < at:
            self._next[who] = (at, held + 1)
            return None
        self._next[who] = (now + self.interval, 0)
        if len(self._next) > self.senders:
            self.flush(now)
        return held

    def due(self) -> float | None:
        """When `flush` has a count to log (None: none held)."""
        return min((at for at, held in self._next.values() if held), default=None)

    def flush(self, now: float) -> None:
        """Log the counts of the senders quiet for `interval` and forget them (and, beyond
        `senders` of them, the longest quiet)."""
        quiet = [who for who, (at, _) in self._next.items() if at <= now]
        while len(self._next) - len(quiet) > self.senders:
            quiet.append(min((w for w in self._next if w not in quiet),
                             key=lambda w: self._next[w][0]))
        for who in quiet:
            _, held = self._next.pop(who)
            if held:
                SOCKET_LOG.info("command target: %d more from %s", held, who)
