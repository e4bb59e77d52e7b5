"""The Protocol 2.0 instructions a mock bus answers (ping, read, write, reg write / action,
reboot, factory reset, clear, sync and bulk reads and writes, fast sync and bulk reads)."""

from __future__ import annotations

from robotd.bus.mock import codec
from robotd.bus.mock.reply import Reply
from robotd.bus.mock.servo import (
    ACCESS,
    DATA_LENGTH,
    VirtualServo,
)


class Protocol2:
    """Protocol 2.0 instruction handlers (a part of `MockBus`, on its servos, faults and trace)."""

    def _ping(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        self._log(dir="rx", inst="ping", id=dxl_id)
        out = []
        for servo in self._targets(dxl_id, t):
            reply = self._status(servo, 0, servo.get("model_number").to_bytes(2, "little")
                                 + bytes([servo.get("firmware_version")]))
            out.append(Reply(reply.data, reply.delay + self._ping_delay(servo.id)))
        return out

    def _read(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        if len(p) < 4:
            servo = self._live(dxl_id, t)
            return [self._status(servo, DATA_LENGTH)] if servo else []
        addr, length = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
        self._log(dir="rx", inst="read", id=dxl_id, addr=addr, len=length)
        servo = self._live(dxl_id, t) if dxl_id != codec.BROADCAST else None
        if servo is None:
            return []
        err, data = servo.read(addr, length)
        return [self._status(servo, err, data)] if self._answers(servo, "read") else []

    def _write(self, dxl_id: int, p: bytes, t: float, reg: bool = False) -> list[Reply]:
        if len(p) < 3:
            servo = self._live(dxl_id, t)
            return [self._status(servo, DATA_LENGTH)] if servo else []
        addr, data = int.from_bytes(p[:2], "little"), p[2:]
        self._log(dir="rx", inst="reg_write" if reg else "write", id=dxl_id, addr=addr,
                  len=len(data), value=int.from_bytes(data, "little"))
        out = []
        for servo in self._targets(dxl_id, t):
            if reg:
                servo.pending = (addr, data)
                err = 0
            else:
                err = self._apply(servo, addr, data)
            if dxl_id != codec.BROADCAST and self._answers(servo, "write"):
                out.append(self._status(servo, err))
        return out

    def _reg_write(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        return self._write(dxl_id, p, t, reg=True)

    def _apply(self, servo: VirtualServo, addr: int, data: bytes) -> int:
        err, changes = servo.write(addr, data, self.clock())
        for item, value in changes:
            self._log(event="reg", id=servo.id, item=item, value=value)
            if item == "torque_enable" and value and self.torque_at is None:
                self.torque_at = self.now()
        return err

    def _action(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        self._log(dir="rx", inst="action", id=dxl_id)
        out = []
        for servo in self._targets(dxl_id, t):
            err = 0
            if servo.pending is not None:
                err = self._apply(servo, *servo.pending)
                servo.pending = None
            if dxl_id != codec.BROADCAST and self._answers(servo, "write"):
                out.append(self._status(servo, err))
        return out

    def _reboot(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        self._log(dir="rx", inst="reboot", id=dxl_id)
        out = []
        for servo in self._targets(dxl_id, t):
            if dxl_id != codec.BROADCAST:
                out.append(self._status(servo, 0))
            servo.reboot(self.clock())
            self._log(event="reboot", id=servo.id)
        return out

    def _factory_reset(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        self._log(dir="rx", inst="factory_reset", id=dxl_id)
        out = []
        for servo in self._targets(dxl_id, t):
            if servo.torque:
                out.append(self._status(servo, ACCESS))
                continue
            servo.table[:] = servo.defaults
            out.append(self._status(servo, 0))
        return out if dxl_id != codec.BROADCAST else []

    def _clear(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        self._log(dir="rx", inst="clear", id=dxl_id)
        return [self._status(s, 0) for s in self._targets(dxl_id, t)
                if dxl_id != codec.BROADCAST]

    def _sync_write(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        addr, length = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
        values = {}
        i = 4
        while length and i + 1 + length <= len(p):
            sid, data = p[i], p[i + 1: i + 1 + length]
            values[sid] = int.from_bytes(data, "little")
            servo = self._live(sid, t)
            if servo is not None:
                self._apply(servo, addr, data)
            i += 1 + length
        self._log(dir="rx", inst="sync_write", ids=list(values), addr=addr, len=length,
                  values={str(k): v for k, v in values.items()})
        return []

    def _bulk_write(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        i, ids = 0, []
        while i + 5 <= len(p):
            sid = p[i]
            addr = int.from_bytes(p[i + 1: i + 3], "little")
            length = int.from_bytes(p[i + 3: i + 5], "little")
            data = p[i + 5: i + 5 + length]
            servo = self._live(sid, t)
            if servo is not None:
                self._apply(servo, addr, data)
            ids.append(sid)
            i += 5 + length
        self._log(dir="rx", inst="bulk_write", ids=ids)
        return []

    def _sync_requests(self, p: bytes, inst: str) -> list[tuple[int, int, int]]:
        """(id, address, length) per servo of a (fast) sync read: one address for all."""
        addr, length = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
        ids = list(p[4:])
        self._log(dir="rx", inst=inst, ids=ids, addr=addr, len=length)
        return [(sid, addr, length) for sid in ids]

    def _bulk_requests(self, p: bytes, inst: str) -> list[tuple[int, int, int]]:
        """(id, address, length) per servo of a (fast) bulk read: 5 bytes each."""
        reqs = [(p[i], int.from_bytes(p[i + 1: i + 3], "little"),
                 int.from_bytes(p[i + 3: i + 5], "little")) for i in range(0, len(p) - 4, 5)]
        self._log(dir="rx", inst=inst, ids=[r[0] for r in reqs])
        return reqs

    def _sync_read(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        return self._chain(self._sync_requests(p, "sync_read"), t)

    def _bulk_read(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        return self._chain(self._bulk_requests(p, "bulk_read"), t)

    def _chain(self, reqs: list[tuple[int, int, int]], t: float) -> list[Reply]:
        """Sync/bulk read: each servo answers with its own status packet, in the order asked,
        after the one before it; a silent servo is skipped (the others still answer)."""
        out, values = [], {}
        self._read_by_group(reqs)
        for sid, addr, length in reqs:
            servo = self._live(sid, t)
            if servo is not None:
                err, data = servo.read(addr, length)
                values[sid] = data
                out.append(self._status(servo, err, data))
        self._log_answers(reqs, values)
        return out

    def _read_by_group(self, reqs: list[tuple[int, int, int]]) -> None:
        """A servo whose hand waits for the host's first group read of it (`--hand
        ID:TICKS:@START`: a leader arm, moved once its follower's loop reads it) starts now."""
        for sid, _, _ in reqs:
            servo = self.servos.get(sid)
            if servo is not None and servo.hand_after_read is not None and servo.hand_from is None:
                servo.hand_from = self.clock() + servo.hand_after_read

    def _log_answers(self, reqs: list[tuple[int, int, int]], values: dict[int, bytes]) -> None:
        """The trace's record of what a group read answered: each servo's value (little-endian,
        signed) where it asked one register of at most 4 bytes (e.g. Present Position)."""
        if self.trace is None or not reqs or reqs[0][2] > 4:
            return
        self._log(event="answer", addr=reqs[0][1], values={
            str(sid): int.from_bytes(data, "little", signed=True) for sid, data in values.items()})

    def _fast_sync_read(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        return self._fast(self._sync_requests(p, "fast_sync_read"), t)

    def _fast_bulk_read(self, dxl_id: int, p: bytes, t: float) -> list[Reply]:
        return self._fast(self._bulk_requests(p, "fast_bulk_read"), t)

    def _fast(self, reqs: list[tuple[int, int, int]], t: float) -> list[Reply]:
        """Fast sync/bulk read: one status packet from 0xFE holding [ERR, ID, data, CRC] per
        servo, each CRC over the packet so far (so the last one is the packet's CRC). A silent
        servo breaks the chain: the packet stops where it should have answered and its length
        field no longer matches — the host sees a corrupt or timed-out reply. Not byte-stuffed,
        as dynamixel_sdk's fast-read parser expects."""
        pieces, first, values = [], None, {}
        self._read_by_group(reqs)
        for sid, addr, length in reqs:
            servo = self._live(sid, t)
            if servo is None:
                break
            first = first or servo
            err, data = servo.read(addr, length)
            values[sid] = data
            pieces.append(bytes([err | servo.alert(), sid]) + data)
        self._log_answers(reqs, values)
        if first is None:
            return []
        full = 1 + sum(length + 4 for _, _, length in reqs)  # what the whole chain sends
        out = bytearray(codec.HEADER2 + bytes([codec.BROADCAST, full & 0xFF, full >> 8,
                                               codec.STATUS]))
        crc = codec.crc16(out)
        for piece in pieces:
            out += piece
            crc = codec.crc16(piece, crc)  # over the packet so far, incrementally
            tail = bytes([crc & 0xFF, crc >> 8])
            out += tail
            crc = codec.crc16(tail, crc)
        return [Reply(self._corrupt(bytes(out)), self._reply_delay(first))]
