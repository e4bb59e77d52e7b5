"""One control-socket connection's state: its buffers, its request budget, the request it waits
for, and (for a state-stream subscriber) its frame schedule. The server (`ControlServer`) does
the I/O; this keeps the bookkeeping of the bytes."""

from __future__ import annotations

import socket
from dataclasses import dataclass, field


@dataclass(eq=False)
class Connection:
    """A connected client (its socket is non-blocking)."""

    key: int
    sock: socket.socket
    last_active: float
    tokens: float
    refilled: float
    inbuf: bytearray = field(default_factory=bytearray)
    pos: int = 0  # start of the next unparsed line in inbuf
    outbuf: bytearray = field(default_factory=bytearray)
    partial_since: float | None = None  # an unfinished line waits since then
    discarding: bool = False  # inside an over-long line: dropped up to its newline
    in_flight: int = 0  # the request waiting for the loop (0: none)
    reply_due: float = 0.0
    seq: int = 0
    eof: bool = False
    closed: bool = False
    events: int = 0
    stream_rate: float = 0.0  # a state-stream subscriber's frames per second (0: none)
    stream_next: float = 0.0  # its next frame is due then (the server's clock)
    stream_snap: object = None  # the snapshot of its last frame
    peer: str = "?"  # the process on the other end (SO_PEERCRED): "pid 12, uid 1000"

    def line_pending(self) -> bool:
        """A whole line is waiting in the input buffer."""
        return self.inbuf.find(b"\n", self.pos) >= 0

    def received(self, data: bytes, now: float) -> None:
        """Bytes read from the socket (b"": its end of file). A last line without its newline
        is still a request; the rest of an over-long line is dropped up to its newline."""
        if not data:
            self.eof = True
            if len(self.inbuf) > self.pos and not self.discarding:
                self.inbuf += b"\n"
            return
        if self.pos:
            del self.inbuf[: self.pos]
            self.pos = 0
        if self.discarding:
            nl = data.find(b"\n")
            if nl < 0:
                data = b""
            else:
                data, self.discarding = data[nl + 1:], False
        self.inbuf += data
        self.last_active = now

    def overlong(self, limit: int) -> bool:
        """No newline within `limit` bytes of an unfinished line: its bytes are dropped, and the
        rest of it as it comes (True once, when that starts)."""
        if len(self.inbuf) - self.pos <= limit or self.discarding:
            return False
        del self.inbuf[:]
        self.pos = 0
        self.discarding = True
        return True

    def take_line(self) -> bytes | None:
        """The next whole line (without its newline) when the request budget allows one (it is
        spent), else None."""
        nl = self.inbuf.find(b"\n", self.pos)
        if nl < 0 or self.tokens < 1.0:
            return None
        self.tokens -= 1.0
        line = bytes(self.inbuf[self.pos:nl])
        self.pos = nl + 1
        return line

    def note_partial(self, now: float) -> None:
        """After parsing: drop what was parsed; note since when an unfinished line waits."""
        if self.pos == len(self.inbuf):
            del self.inbuf[:]
            self.pos = 0
        unfinished = (self.discarding or len(self.inbuf) > self.pos) and not self.line_pending()
        if not unfinished:
            self.partial_since = None
        elif self.partial_since is None:
            self.partial_since = now

    def done(self) -> bool:
        """After the client's end of file: every line answered and sent."""
        return self.eof and not self.in_flight and not self.outbuf and not self.line_pending()

    def refill(self, now: float, rate: float, burst: float) -> bool:
        """Refill the request budget at `rate` per second up to `burst`; True when lines held
        back for want of it may be parsed now."""
        budget = min(burst, self.tokens + (now - self.refilled) * rate)
        self.refilled = now
        resumed = budget >= 1.0 > self.tokens
        self.tokens = budget
        return resumed
