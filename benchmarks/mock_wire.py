"""The mock bus's wire timing on the wall clock, over the pty and in-process: what the tests check
on the timing model (tests/test_bus_mock.py: `wire_schedule`, on a stepping port clock), measured
as a client sees it. 20 XM430-W350 at 57.6 kbit/s (the wire's time far above the machine's
scheduling noise; on a busy machine the figures only grow).

Prints one JSON line: {"in-process": {...}, "pty": {...}}, each {"attach", "return_delay_ms"
(round trip with the factory Return Delay Time minus with 0; the model says 0.5),
"write_read_wire_ms" (a Sync Write of 20 goals then a Fast Sync Read: the bytes' time on the
line), "write_read_elapsed_ms" (measured; the model says equal to the wire time), "read_ok"}.
"""

from __future__ import annotations

import json
import sys
import time

import dynamixel_sdk as sdk

from robotd.bus.mock import MockBus, MockPort
from robotd.bus.mock.pty import PtyServer
from robotd.servos.model import servo_models

BAUD = 57_600
GOAL, PRESENT = 116, 132


def measure(attach: str) -> dict:
    xm = servo_models()["XM430-W350"]
    bus = MockBus.from_table({i: xm for i in range(1, 21)}, baudrate=BAUD)
    server = PtyServer(bus) if attach == "pty" else None
    port = sdk.PortHandler(server.start()) if server is not None else MockPort(bus)
    interval = sys.getswitchinterval()
    # The servos answer from a thread of this process over the pty: switch the GIL sooner
    # than Python's 5 ms while timing (a real adapter has no GIL).
    sys.setswitchinterval(1e-4)
    try:
        port.setBaudRate(BAUD)
        ph = sdk.PacketHandler(2.0)

        def round_trip() -> float:
            t0 = time.perf_counter()
            for _ in range(10):
                ph.read4ByteTxRx(port, 8, PRESENT)
            return (time.perf_counter() - t0) / 10

        slow = min(round_trip() for _ in range(3))
        ph.write1ByteTxRx(port, 8, 9, 0)
        fast = min(round_trip() for _ in range(3))
        write = sdk.GroupSyncWrite(port, ph, GOAL, 4)
        read = sdk.GroupSyncRead(port, ph, PRESENT, 4)
        for i in range(1, 21):
            write.addParam(i, [0, 8, 0, 0])
            read.addParam(i)
        ph.write1ByteTxOnly(port, sdk.BROADCAST_ID, 9, 0)
        time.sleep(0.05)
        before = bus.bytes_in + bus.bytes_out
        t0 = time.monotonic()
        ok = write.txPacket() == sdk.COMM_SUCCESS and read.fastSyncRead() == sdk.COMM_SUCCESS
        elapsed = time.monotonic() - t0
        wire = (bus.bytes_in + bus.bytes_out - before) * 10 / BAUD
    finally:
        sys.setswitchinterval(interval)
        port.closePort()
        if server is not None:
            server.stop()
    return {"attach": attach, "return_delay_ms": round(1e3 * (slow - fast), 3),
            "write_read_wire_ms": round(1e3 * wire, 3),
            "write_read_elapsed_ms": round(1e3 * elapsed, 3), "read_ok": ok}


def main() -> None:
    print(json.dumps({attach: measure(attach) for attach in ("in-process", "pty")}), flush=True)


if __name__ == "__main__":
    main()
