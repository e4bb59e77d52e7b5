"""A chain of virtual servos answering Dynamixel instructions byte for byte, with faults and a
trace. Attach it in-process (`MockPort`, for dynamixel_sdk) or over a pseudo-terminal (`pty`)."""

from __future__ import annotations

import json
import random
import threading
import time
from collections.abc import Callable
from typing import IO

from robotd.bus.mock import codec
from robotd.bus.mock.faults import Faults, Window
from robotd.bus.mock.protocol1 import Protocol1
from robotd.bus.mock.protocol2 import Protocol2
from robotd.bus.mock.reply import Reply
from robotd.bus.mock.servo import (
    CRC_ERROR,
    INSTRUCTION_ERROR,
    VirtualServo,
)
from robotd.servos.model import ServoModel

__all__ = ["NAMES", "Faults", "MockBus", "Reply", "Window", "wire_schedule"]

NAMES = {0x01: "ping", 0x02: "read", 0x03: "write", 0x04: "reg_write", 0x05: "action",
         0x06: "factory_reset", 0x08: "reboot", 0x10: "clear", 0x82: "sync_read",
         0x83: "sync_write", 0x8A: "fast_sync_read", 0x92: "bulk_read", 0x93: "bulk_write",
         0x9A: "fast_bulk_read"}


def wire_schedule(start: float, wire_free: float, sent: int, replies: list[Reply],
                  byte_time: float) -> tuple[list[float], float]:
    """The half-duplex line's timing model, shared by both attachments: `sent` bytes written at
    `start` go on the line once it is free (`wire_free`), 10 bits each (`byte_time`); each reply
    starts its Return Delay Time after the previous bytes end. Returns the time each reply's last
    byte arrives, and the time the line is free again."""
    done = max(start, wire_free) + sent * byte_time
    times = []
    for reply in replies:
        done += reply.delay + len(reply.data) * byte_time
        times.append(done)
    return times, done


class MockBus(Protocol2, Protocol1):
    """The servo side of a bus: `feed(bytes)` returns the replies, in order, with their delays."""

    def __init__(self, servos: list[VirtualServo], protocol: float = 2.0, baudrate: int = 1_000_000,
                 faults: Faults | None = None, trace: IO[str] | None = None, seed: int = 0,
                 clock: Callable[[], float] = time.monotonic, name: str | None = None):
        """`name`: the bus's name in a several-bus robot (each trace event says it)."""
        self.name = name
        self.servos = {s.id: s for s in servos}
        self.protocol = protocol
        self.baudrate = baudrate
        self.faults = faults or Faults()
        self.trace = trace
        self.clock = clock
        self.t0 = clock()
        self.framer = codec.Framer(protocol)
        self.rng = random.Random(seed)
        self.lock = threading.Lock()
        self.instructions = 0  # count of instructions received
        self.bytes_in = 0
        self.bytes_out = 0
        self.torque_at: float | None = None  # s since the start when a torque first came on
        self.pings: dict[int, int] = {}  # id → pings answered (for `Faults.late_ping`)
        self._quiet: set[int] = set()  # servos silent now (`Faults.silent`), for the trace
        for dxl_id, ticks in self.faults.hand.items():
            if dxl_id in self.servos:
                self.servos[dxl_id].hand_to = float(ticks)
                start = self.faults.hand_from.get(dxl_id)
                if dxl_id in self.faults.hand_after_torque:
                    self.servos[dxl_id].hand_after = start
                elif dxl_id in self.faults.hand_after_read:
                    self.servos[dxl_id].hand_after_read = start
                elif start is not None:
                    self.servos[dxl_id].hand_from = self.t0 + start
        for dxl_id, ticks in self.faults.grip.items():
            if dxl_id in self.servos:
                self.servos[dxl_id].obstacle = float(ticks)

    @classmethod
    def from_table(cls, servos: dict[int, ServoModel], baudrate: int = 1_000_000, **kw) -> MockBus:
        """Servos id → model, each starting away from its centre with a stale goal register."""
        chain = []
        protocols = {m.protocol for m in servos.values()}
        code = {v: k for k, v in next(iter(servos.values())).baud_codes.items()}.get(baudrate, 1)
        for dxl_id, model in sorted(servos.items()):
            span = model.position_max_ticks - model.position_min_ticks
            offset = ((dxl_id * 37) % 41 - 20) / 400 * span  # ±5 % of the span, per id
            centre = model.center_ticks
            chain.append(VirtualServo(dxl_id, model, code, centre + offset,
                                      goal_stale=int(centre - offset * 3)))
        return cls(chain, protocols.pop() if len(protocols) == 1 else 2.0, baudrate, **kw)

    def now(self) -> float:
        return self.clock() - self.t0

    def vanished(self) -> bool:
        return self.faults.vanished(self.now(), self.torque_at)

    # --- the wire -------------------------------------------------------------------------
    def feed(self, data: bytes) -> list[Reply]:
        with self.lock:
            self.bytes_in += len(data)
            replies: list[Reply] = []
            for inst in self.framer.feed(data):
                answers = [self._short(r) for r in self._handle(inst)]
                replies.extend(answers)
                if self.trace is not None:  # the bytes each exchange puts on the line
                    self._log(wire=NAMES.get(inst.instruction, "?"), out=len(inst.raw),
                              back=sum(len(r.data) for r in answers), replies=len(answers))
            for r in replies:
                self.bytes_out += len(r.data)
            return replies

    def _short(self, reply: Reply) -> Reply:
        """`Faults.short_reads`: before the first torque-on, a reply loses a random tail."""
        p = self.faults.short_reads
        if p <= 0 or self.torque_at is not None or len(reply.data) < 2 or self.rng.random() >= p:
            return reply
        return Reply(reply.data[: self.rng.randrange(1, len(reply.data))], reply.delay)

    def _ping_delay(self, dxl_id: int) -> float:
        """The extra delay of this ping's reply (`Faults.late_ping`)."""
        n = self.pings[dxl_id] = self.pings.get(dxl_id, 0) + 1
        late = self.faults.late_ping.get(dxl_id)
        if late is None or (late[1] and n > late[1]):
            return 0.0
        self._log(event="fault", kind="late_ping", id=dxl_id, delay=late[0])
        return late[0]

    def _reply_delay(self, servo: VirtualServo) -> float:
        return servo.get("return_delay_time") * 2e-6 + self.faults.delay

    def _corrupt(self, data: bytes) -> bytes:
        f = self.faults.corrupt_fraction
        if f <= 0:
            return data
        out = bytearray(data)
        for i in range(len(out)):
            if self.rng.random() < f:
                out[i] ^= 1 << self.rng.randrange(8)
        return bytes(out)

    def _log(self, **event) -> None:
        if self.trace is not None:
            event["t"] = round(self.clock(), 6)
            if self.name is not None:
                event["bus"] = self.name
            self.trace.write(json.dumps(event) + "\n")

    def _events(self, t: float) -> None:
        for dxl_id in list(self.faults.overload):
            if self.faults.overload_due(dxl_id, t, self.torque_at) and dxl_id in self.servos:
                self.servos[dxl_id].overload()
                del self.faults.overload[dxl_id]
                self._log(event="fault", kind="overload", id=dxl_id)

    def _live(self, dxl_id: int, t: float) -> VirtualServo | None:
        servo = self.servos.get(dxl_id)
        if servo is None:
            return None
        if self.faults.is_silent(dxl_id, t, self.torque_at):
            if dxl_id not in self._quiet:  # the trace says when a silence met its first request
                self._quiet.add(dxl_id)
                self._log(event="fault", kind="silent", id=dxl_id)
            return None
        if dxl_id in self._quiet:
            self._quiet.discard(dxl_id)
            self._log(event="fault", kind="answers_again", id=dxl_id)
        servo.update(self.clock())
        return servo

    # --- instructions ---------------------------------------------------------------------
    def _handle(self, inst: codec.Instruction) -> list[Reply]:
        t = self.now()
        self.instructions += 1
        self._events(t)
        name = NAMES.get(inst.instruction, f"0x{inst.instruction:02x}")
        if inst.protocol == 1.0:
            return self._handle1(inst, name, t)
        if not inst.crc_ok:
            self._log(dir="rx", inst=name, id=inst.id, crc="bad")
            servo = self._live(inst.id, t) if inst.id != codec.BROADCAST else None
            return [self._status(servo, CRC_ERROR)] if servo else []
        p = inst.params
        handler = getattr(self, f"_{name}", None)
        if handler is None:
            self._log(dir="rx", inst=name, id=inst.id)
            servo = self._live(inst.id, t)
            return [self._status(servo, INSTRUCTION_ERROR)] if servo else []
        return handler(inst.id, p, t)

    def _status(self, servo: VirtualServo, error: int, params: bytes = b"") -> Reply:
        data = codec.status2(servo.id, error | servo.alert(), params)
        return Reply(self._corrupt(data), self._reply_delay(servo))

    def _answers(self, servo: VirtualServo, kind: str) -> bool:
        """Status Return Level: 0 ping only, 1 ping and reads, 2 everything."""
        level = servo.get("status_return_level")
        return kind == "ping" or level >= 2 or (level == 1 and kind == "read")

    def _targets(self, dxl_id: int, t: float) -> list[VirtualServo]:
        if dxl_id == codec.BROADCAST:
            return [s for i, s in sorted(self.servos.items()) if self._live(i, t)]
        servo = self._live(dxl_id, t)
        return [servo] if servo else []
