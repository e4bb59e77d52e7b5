"""`robotd scan`: find every servo on a port at every baud rate and protocol (bring-up)."""

from __future__ import annotations

from dataclasses import dataclass

import dynamixel_sdk as sdk

from robotd.bus.dynamixel import ExclusivePortHandler
from robotd.bus.servo_model import servo_model_by_number
from robotd.model.robot import Robot

P2_BAUDS = [1_000_000, 57_600, 2_000_000, 3_000_000, 4_000_000, 115_200, 9_600]
P1_BAUDS = [1_000_000, 57_600, 500_000, 115_200, 9_600]


@dataclass
class Found:
    id: int
    model_number: int
    firmware: int | None
    baudrate: int
    protocol: float

    @property
    def model(self) -> str:
        m = servo_model_by_number(self.model_number)
        return m.name if m else f"unknown model {self.model_number}"


def scan(port_name: str, bauds: list[int] | None = None, protocols: list[float] | None = None,
         ids: range = range(0, 253)) -> list[Found]:
    found: list[Found] = []
    port = ExclusivePortHandler(port_name, latency_ms=1)
    try:
        for protocol in protocols or [2.0, 1.0]:
            ph = sdk.PacketHandler(protocol)
            for baud in bauds or (P2_BAUDS if protocol == 2.0 else P1_BAUDS):
                if not port.setBaudRate(baud):
                    continue
                if protocol == 2.0:
                    replies, result = ph.broadcastPing(port)
                    for dxl_id, (number, firmware) in sorted(replies.items()):
                        if dxl_id in ids:
                            found.append(Found(dxl_id, number, firmware, baud, protocol))
                else:
                    for dxl_id in ids:
                        number, result, _ = ph.ping(port, dxl_id)
                        if result == sdk.COMM_SUCCESS:
                            firmware, r2, _ = ph.read1ByteTxRx(port, dxl_id, 2)
                            found.append(Found(dxl_id, number,
                                               firmware if r2 == sdk.COMM_SUCCESS else None,
                                               baud, protocol))
    finally:
        if port.is_open:
            port.closePort()
    return found


def compare(found: list[Found], robot: Robot) -> list[str]:
    """Differences between what is on the bus and what the config expects."""
    problems = []
    by_id = {f.id: f for f in found}
    bus = robot.config.bus
    for j in robot.joints:
        f = by_id.get(j.id)
        if f is None:
            problems.append(f"missing: id {j.id} ({j.name}, {j.servo.name}) did not answer")
            continue
        if f.model_number != j.servo.model_number:
            problems.append(f"wrong model: id {j.id} ({j.name}) is {f.model}, the config says "
                            f"{j.servo.name}")
        if f.baudrate != bus.baudrate or f.protocol != bus.protocol:
            problems.append(f"id {j.id} ({j.name}) answers at {f.baudrate} bit/s protocol "
                            f"{f.protocol}, the config says {bus.baudrate} protocol {bus.protocol}")
    configured = {j.id for j in robot.joints}
    for f in found:
        if f.id not in configured:
            problems.append(f"not in the config: id {f.id} ({f.model}) at {f.baudrate} bit/s "
                            f"protocol {f.protocol}")
    return problems
