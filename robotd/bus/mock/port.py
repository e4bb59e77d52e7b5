"""In-process attachment: a dynamixel_sdk PortHandler whose wire is a MockBus.

Writes go to the bus. The half-duplex line is timed as on the pty (`robotd.bus.mock.pty`):
what is written takes its transmission time at the bus baud rate after whatever is still on the
line, and a reply becomes readable once its Return Delay Time and its own transmission time
have passed after that, so timing (Return Delay Time, baud) shows as on a real adapter.
"""

from __future__ import annotations

import time

from dynamixel_sdk import PortHandler

from robotd.bus.mock.bus import MockBus


class MockPort(PortHandler):
    """Drop-in for `PortHandler(path)`: pass it to PacketHandler and the Group* classes."""

    def __init__(self, bus: MockBus, name: str = "mock", latency_ms: float = 1.0):
        super().__init__(name)
        self.bus = bus
        self.latency_ms = latency_ms  # the adapter this port stands for (FTDI at 1 ms)
        self._rx: list[tuple[float, bytes]] = []  # (time the bytes are complete, bytes)
        self._wire_free = 0.0  # monotonic time the line is next idle
        self.written = 0

    # serial side -----------------------------------------------------------------------------
    def setupPort(self, cflag_baud):  # noqa: N802 - SDK name
        self.is_open = True
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def setBaudRate(self, baudrate):  # noqa: N802
        self.baudrate = baudrate
        return self.setupPort(baudrate)

    def closePort(self):  # noqa: N802
        self.is_open = False

    def clearPort(self):  # noqa: N802
        self._rx.clear()

    def _ready(self) -> bytes:
        now = time.monotonic()
        out = bytearray()
        while self._rx and self._rx[0][0] <= now:
            out += self._rx.pop(0)[1]
        return bytes(out)

    def getBytesAvailable(self):  # noqa: N802
        return sum(len(b) for t, b in self._rx if t <= time.monotonic())

    def readPort(self, length):  # noqa: N802
        data = self._ready()
        if len(data) > length:
            self._rx.insert(0, (0.0, data[length:]))
            data = data[:length]
        return data

    def setPacketTimeout(self, packet_length):  # noqa: N802 - real latency, not the SDK's 16 ms
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def writePort(self, packet):  # noqa: N802
        data = bytes(packet)
        self.written += len(data)
        byte_time = 10.0 / self.bus.baudrate
        done = max(time.monotonic(), self._wire_free) + len(data) * byte_time
        if self.baudrate == self.bus.baudrate:
            for reply in self.bus.feed(data):
                done += reply.delay + len(reply.data) * byte_time
                self._rx.append((done, reply.data))
        self._wire_free = done
        return len(data)
