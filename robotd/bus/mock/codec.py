"""The servo side of the wire: framing, CRC and byte stuffing of Dynamixel packets.

This is the one place robotd builds packets by hand: it plays the servos. The host side always
goes through dynamixel_sdk.
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER2 = b"\xff\xff\xfd\x00"
HEADER1 = b"\xff\xff"
STATUS = 0x55
BROADCAST = 0xFE


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_TABLE = _crc_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16 of Protocol 2.0: polynomial 0x8005, initial 0, not reflected."""
    for byte in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD inside a packet body (after the header)."""
    out = bytearray()
    run = 0  # how much of FF FF FD has just been seen
    for b in body:
        out.append(b)
        if run == 2 and b == 0xFD:
            out.append(0xFD)
            run = 0
        elif b == 0xFF:
            run = min(run + 1, 2)
        else:
            run = 0
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if (i >= 2 and body[i - 2] == 0xFF and body[i - 1] == 0xFF and body[i] == 0xFD
                and i + 1 < len(body) and body[i + 1] == 0xFD):
            i += 1  # skip the inserted byte
        i += 1
    return bytes(out)


def status2(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A Protocol 2.0 status packet."""
    body = stuff(bytes([STATUS, error]) + params)
    length = len(body) + 2
    pkt = HEADER2 + bytes([dxl_id, length & 0xFF, length >> 8]) + body
    crc = crc16(pkt)
    return pkt + bytes([crc & 0xFF, crc >> 8])


def checksum1(data: bytes) -> int:
    return (~sum(data)) & 0xFF


def status1(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A Protocol 1.0 status packet."""
    core = bytes([dxl_id, len(params) + 2, error]) + params
    return HEADER1 + core + bytes([checksum1(core)])


@dataclass
class Instruction:
    """One parsed instruction packet."""

    protocol: float
    id: int
    instruction: int
    params: bytes
    crc_ok: bool
    raw: bytes


class Framer:
    """Cuts a byte stream into instruction packets, resynchronising on garbage."""

    def __init__(self, protocol: float):
        self.protocol = protocol
        self.buf = bytearray()

    def feed(self, data: bytes) -> list[Instruction]:
        self.buf += data
        out = []
        while True:
            pkt = self._next2() if self.protocol == 2.0 else self._next1()
            if pkt is None:
                return out
            out.append(pkt)

    def _next2(self) -> Instruction | None:
        buf = self.buf
        start = buf.find(HEADER2[:3])
        if start < 0:
            del buf[: max(0, len(buf) - 2)]
            return None
        del buf[:start]
        if len(buf) < 7:
            return None
        if buf[3] != 0x00:  # FF FF FD FD is stuffing, not a header
            del buf[:1]
            return self._next2()
        length = buf[5] | buf[6] << 8
        if length < 3 or length > 1024:
            del buf[:1]
            return self._next2()
        total = 7 + length
        if len(buf) < total:
            return None
        raw = bytes(buf[:total])
        del buf[:total]
        crc_ok = crc16(raw[:-2]) == (raw[-2] | raw[-1] << 8)
        body = unstuff(raw[7:-2])
        return Instruction(2.0, raw[4], body[0], body[1:], crc_ok, raw)

    def _next1(self) -> Instruction | None:
        buf = self.buf
        start = buf.find(HEADER1)
        if start < 0:
            del buf[: max(0, len(buf) - 1)]
            return None
        del buf[:start]
        while len(buf) >= 3 and buf[2] == 0xFF:  # FF FF FF …: slide to the last header byte
            del buf[:1]
        if len(buf) < 4:
            return None
        length = buf[3]
        total = 4 + length
        if length < 2:
            del buf[:2]
            return self._next1()
        if len(buf) < total:
            return None
        raw = bytes(buf[:total])
        del buf[:total]
        ok = checksum1(raw[2:-1]) == raw[-1]
        return Instruction(1.0, raw[2], raw[4], raw[5:-1], ok, raw)
