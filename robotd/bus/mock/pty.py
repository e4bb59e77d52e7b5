"""Pseudo-terminal attachment: the mock bus behind a /dev/pts path any program opens like a USB
adapter (`robotd mockbus`). A client opening the pty at another baud rate gets no answers.

Timing is that of the half-duplex wire at the bus baud rate: the bytes a client writes take
10 bits each on the line, after whatever is still on it; a reply starts the servo's Return
Delay Time after its instruction's last byte and is handed to the client when its own last
byte would arrive. The servos' handling (Python here, microseconds in a servo's firmware) runs
while those bytes are on the line, and only adds when it takes longer than they do. Waits
under 0.2 ms are not slept (a short exchange's answer comes that much early). What is not
modelled is the USB adapter's own latency (up to its latency timer, 1 ms with the udev rule),
beyond the pty's."""

from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty
from pathlib import Path

from robotd.bus.mock.bus import MockBus, wire_schedule

_SPEEDS = {getattr(termios, f"B{b}"): b for b in (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
    1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000) if hasattr(termios, f"B{b}")}


class PtyServer:
    """Serves `bus` on a pty until `stop()`. With `link`, a symlink at that path always points at
    the current pty, so a client can reopen the same path after the bus vanished and came back."""

    def __init__(self, bus: MockBus, link: str | Path | None = None):
        self.bus = bus
        self.link = Path(link) if link else None
        self.master = self.slave = -1
        self.path = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.gone = False

    def _open(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline between clients
        self.path = os.ttyname(self.slave)
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + ".tmp")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self.path)
            tmp.replace(self.link)

    def _close(self) -> None:
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)
        self.master = self.slave = -1

    @property
    def address(self) -> str:
        return str(self.link) if self.link is not None else self.path

    def start(self) -> str:
        self._open()
        self._thread = threading.Thread(target=self.serve, daemon=True, name="mockbus-pty")
        self._thread.start()
        return self.address

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self._close()
        if self.link is not None:
            self.link.unlink(missing_ok=True)

    def _client_baud(self) -> int | None:
        try:
            speed = termios.tcgetattr(self.slave)[5]
        except termios.error:
            return None
        return _SPEEDS.get(speed)  # None when set through termios2 (any rate): accept

    def serve(self) -> None:
        bus = self.bus
        wire_free = 0.0  # monotonic time the line is next idle
        while not self._stop.is_set():
            if bus.vanished():
                if not self.gone:
                    self._close()
                    self.gone = True
                time.sleep(0.01)
                continue
            if self.gone:
                self._open()
                self.gone = False
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            received = time.monotonic()
            baud = self._client_baud()
            if baud is not None and baud != bus.baudrate:
                continue  # wrong baud rate: the servos see noise
            # The model of the line (`wire_schedule`) says when each reply's last byte arrives.
            replies = bus.feed(data)
            times, wire_free = wire_schedule(received, wire_free, len(data), replies,
                                             10.0 / bus.baudrate)
            for reply, at in zip(replies, times, strict=True):
                wait = at - time.monotonic()
                if wait > 2e-4:  # shorter waits are not slept: a loaded machine oversleeps
                    time.sleep(wait)  # them by milliseconds, past the SDK's packet timeout
                try:
                    os.write(self.master, reply.data)
                except OSError:
                    break
