"""The real backend: Dynamixel servos through dynamixel_sdk.

- one GroupSyncWrite per tick for all goals;
- reads by Fast Sync Read; when a servo does not answer, Sync Read collecting every status packet
  that does come, then per-servo reads for the rest: the valid answers are kept, the silent
  servos named;
- Protocol 1.0 servos through per-servo reads (1.0 has no Sync Read);
- the port opened exclusively (a second process is told who holds it);
- packet timeouts from the adapter's real USB latency timer, not the SDK's 16 ms constant;
- reads split into request / collect so the daemon can pipeline them across ticks.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import termios
import time
from collections.abc import Callable
from pathlib import Path

import dynamixel_sdk as sdk
import numpy as np
import serial

from robotd.bus.base import Bus, BusError, BusGone, Present, ServoState
from robotd.bus.goals import JointTicks
from robotd.bus.servo_model import servo_model_by_number
from robotd.model.robot import Joint

log = logging.getLogger("robotd.bus")

_OK = sdk.COMM_SUCCESS
_RETRIES = 3  # configuration reads/writes and pings whose reply was lost are sent again


def usb_latency_timer(port: str) -> int | None:
    """The FTDI adapter's latency timer [ms] from sysfs, None when the port has none."""
    name = Path(os.path.realpath(port)).name
    candidates = []
    for base in ("/sys/bus/usb-serial/devices", "/sys/class/tty"):
        candidates += [Path(base) / name / "latency_timer",
                       Path(base) / name / "device" / "latency_timer"]
    # Under PrivateDevices= the port is a bare device node (no ttyUSBn name): by its numbers.
    with contextlib.suppress(OSError):
        dev = os.stat(port).st_rdev
        candidates.append(Path(f"/sys/dev/char/{os.major(dev)}:{os.minor(dev)}/device/"
                               "latency_timer"))
    for path in candidates:
        try:
            return int(path.read_text().strip())
        except (OSError, ValueError):
            continue
    return None


def holders(port: str) -> list[tuple[int, str]]:
    """(pid, command line) of processes that have `port` open."""
    target = os.path.realpath(port)
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            for fd in (proc / "fd").iterdir():
                if os.path.realpath(fd) == target:
                    cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
                    out.append((int(proc.name), cmd))
                    break
        except OSError:
            continue
    return out


class ExclusivePortHandler(sdk.PortHandler):
    """PortHandler that opens the port exclusively and times packets on the real latency."""

    def __init__(self, port_name: str, latency_ms: float):
        super().__init__(port_name)
        self.latency_ms = latency_ms

    def setupPort(self, cflag_baud):  # noqa: N802 - the SDK's name
        if self.is_open:
            self.closePort()
        try:
            self.ser = serial.Serial(port=self.port_name, baudrate=self.baudrate,
                                     bytesize=serial.EIGHTBITS, timeout=0, exclusive=True)
        except serial.SerialException as exc:
            text = str(exc)
            if "No such file" in text or "could not open port" in text and "[Errno 2]" in text:
                raise BusError(f"cannot open {self.port_name}: no such device "
                               "(is the USB adapter plugged in?)") from None
            if "Resource temporarily unavailable" in text or "[Errno 11]" in text or \
                    "exclusively lock" in text:
                who = ", ".join(f"pid {p} ({c[:60]})" for p, c in holders(self.port_name))
                raise BusError(f"port {self.port_name} is in use"
                               + (f" by {who}" if who else " by another process")) from None
            if "Permission denied" in text or "[Errno 13]" in text:
                raise BusError(f"cannot open {self.port_name}: permission denied (add the user to "
                               "the dialout group)") from None
            raise BusError(f"cannot open {self.port_name}: {text}") from None
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def setPacketTimeout(self, packet_length):  # noqa: N802
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def getCFlagBaud(self, baudrate):  # noqa: N802 - pyserial sets any rate on Linux
        return baudrate


class DynamixelBus(Bus):
    """`joints`: the configured joints (with servo model, id, direction, offset, range)."""

    def __init__(self, joints: list[Joint], port: str | sdk.PortHandler, baudrate: int,
                 protocol: float = 2.0, return_delay_us: int = 0, latency_ms: int = 1,
                 clock: Callable[[], float] = time.monotonic):
        """`clock`: the time stamped on each read (the daemon's clock, so a virtual one keeps the
        servos' reply window on the same time line as the loop)."""
        self.clock = clock
        self.joints = [j for j in joints if j.servo is not None]
        self.ids = [j.id for j in self.joints]
        self.by_id = {j.id: j for j in self.joints}
        self.baudrate = baudrate
        self.protocol = protocol
        self.return_delay_us = return_delay_us
        self.expected_latency = latency_ms
        self._port_arg = port
        self.port: sdk.PortHandler | None = None
        self.ph = sdk.PacketHandler(protocol)
        models = {j.servo.name for j in self.joints}
        self.model = self.joints[0].servo if self.joints else None
        item = lambda name: {(j.servo.item(name).address, j.servo.item(name).size)  # noqa: E731
                             for j in self.joints}
        self.uniform = len(item("present_position")) == 1 and len(item("goal_position")) == 1
        if not self.uniform:
            log.info("servo models with different tables on one bus (%s): bulk reads",
                     ", ".join(sorted(models)))
        self._conv = JointTicks(self.joints)
        self._goals: sdk.GroupSyncWrite | None = None  # one Sync Write group per open port
        self._pending: str | None = None  # a read sent whose answer is not collected yet
        self._answer: Present | None = None  # … collected early, before a transmission
        self._extended = False

    # --- open / close -------------------------------------------------------------------------
    def open(self) -> None:
        if isinstance(self._port_arg, sdk.PortHandler):
            self.port = self._port_arg
        else:
            latency = usb_latency_timer(self._port_arg)
            if latency is not None and latency > 1:
                log.warning("%s: USB latency timer is %d ms; set it to 1 ms "
                            "(udev rule systemd/99-dynamixel.rules) or every read waits that long",
                            self._port_arg, latency)
            self.port = ExclusivePortHandler(
                self._port_arg, latency if latency is not None else self.expected_latency)
        if not self.port.setBaudRate(self.baudrate):
            raise BusError(f"cannot set {self.baudrate} bit/s on {self.port.getPortName()}")
        if self.uniform and self.joints:
            item = self.model.item("goal_position")
            self._goals = sdk.GroupSyncWrite(self.port, self.ph, item.address, item.size)
            for j in self.joints:
                self._goals.addParam(j.id, [0] * item.size)

    def close(self) -> None:
        self._pending = self._answer = None
        if self.port is not None and self.port.is_open:
            with contextlib.suppress(OSError):
                self.port.closePort()
        self.port = None

    # --- helpers ------------------------------------------------------------------------------
    def _check(self, result: int, error: int, what: str) -> None:
        if result != _OK:
            raise BusError(f"{what}: {self.ph.getTxRxResult(result)}")
        if error & 0x7F:
            raise BusError(f"{what}: {self.ph.getRxPacketError(error)}")

    def _settle(self) -> None:
        """The bus is half duplex: nothing is sent while servos may still be answering a read.
        A pending read is collected first, and its answer kept for `collect_present`."""
        if self._pending is not None:
            self._answer = self.collect_present()

    def _io(self, fn, *args):
        try:
            return fn(*args)
        except (OSError, serial.SerialException, termios.error) as exc:
            raise BusGone(f"{self.port.getPortName() if self.port else 'port'} is gone: "
                          f"{exc}") from None

    def _write(self, dxl_id: int, item: str, value: int) -> None:
        self._settle()
        j = self.by_id[dxl_id]
        it = j.servo.item(item)
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}
        value %= 1 << (8 * it.size)
        for _ in range(_RETRIES):
            result, error = self._io(fn[it.size], self.port, dxl_id, it.address, value)
            if result == _OK:
                break
        self._check(result, error, f"servo {dxl_id} ({j.name}): write {item}={value}")

    def _read(self, dxl_id: int, item: str) -> int:
        self._settle()
        j = self.by_id[dxl_id]
        it = j.servo.item(item)
        for _ in range(_RETRIES):
            data, result, error = self._io(self.ph.readTxRx, self.port, dxl_id, it.address,
                                           it.size)
            if result == _OK and len(data) == it.size:
                break
            if result == _OK:  # a late status of an earlier request: not this answer
                result = sdk.COMM_RX_CORRUPT
        self._check(result, error, f"servo {dxl_id} ({j.name}): read {item}")
        return int.from_bytes(bytes(data), "little")

    # --- bring-up -----------------------------------------------------------------------------
    def ping_all(self) -> dict[int, int]:
        self._settle()
        found, problems = {}, []
        for j in self.joints:
            for _ in range(_RETRIES):  # a reply lost to noise is not a missing servo
                number, result, _ = self._io(self.ph.ping, self.port, j.id)
                if result == _OK:
                    break
            if result != _OK:
                problems.append(f"servo {j.id} ({j.name}) does not answer on "
                                f"{self.port.getPortName()} at {self.baudrate} bit/s")
                continue
            found[j.id] = number
            if number != j.servo.model_number:
                actual = servo_model_by_number(number)
                problems.append(
                    f"servo {j.id} ({j.name}) is model {number}"
                    f"{f' ({actual.name})' if actual else ''}, the config says {j.servo.name} "
                    f"({j.servo.model_number})")
        if problems:
            raise BusError(problems)
        return found

    def configure(self, watchdog: float | None = None,
                  profile_velocity: float | None = None) -> None:
        """Written only where the value differs (EEPROM wears), torque off for EEPROM items.
        A time-based profile (Drive Mode bit 2 on X series) is switched to velocity-based: the
        speed limit is a speed, not the duration of a move."""
        for j in self.joints:
            m = j.servo
            wanted: list[tuple[str, int]] = [("return_delay_time", self.return_delay_us // 2)]
            lo, hi = sorted(int(m.rad_to_ticks(x, j.direction, j.offset))
                            for x in (j.lower, j.upper))
            if m.protocol == 2.0:
                wanted += [("operating_mode", m.position_mode), ("min_position_limit", lo),
                           ("max_position_limit", hi)]
            else:
                wanted += [("cw_angle_limit", lo), ("ccw_angle_limit", hi)]
            eeprom = [(k, v) for k, v in wanted if self._read(j.id, k) != v % (
                1 << 8 * m.item(k).size)]
            bit = m.time_based_profile_bit
            if bit is not None and m.has("drive_mode"):
                mode = self._read(j.id, "drive_mode")
                if mode >> bit & 1:
                    eeprom.append(("drive_mode", mode & ~(1 << bit)))
            if eeprom:
                self._write(j.id, "torque_enable", 0)
                for k, v in eeprom:
                    self._write(j.id, k, v)
                log.info("servo %d (%s): wrote %s", j.id, j.name,
                         ", ".join(f"{k}={v}" for k, v in eeprom))
            if m.has("profile_acceleration"):
                self._write(j.id, "profile_acceleration", 0)  # 0: the servo's own, unlimited
            if m.has("bus_watchdog"):
                self._write(j.id, "bus_watchdog", 0)  # also clears an expired watchdog
                if watchdog:
                    self._write(j.id, "bus_watchdog", max(1, min(127, round(watchdog / 0.02))))
        self.set_profile_velocity(profile_velocity)

    def set_profile_velocity(self, rad_s: float | None) -> None:
        """Profile Velocity (Protocol 2.0) or Moving Speed (1.0) of every servo, in the servo's
        units, rounded down: a servo never moves faster than `rad_s` toward its goal. None: 0,
        the goals followed directly."""
        for j in self.joints:
            m = j.servo
            if m.has(m.speed_item):
                self._write(j.id, m.speed_item, m.speed_units(rad_s))

    # --- reads --------------------------------------------------------------------------------
    def _block(self, extended: bool) -> tuple[int, int]:
        """(address, length) read per servo: the position, or current … temperature."""
        m = self.model
        pos = m.item("present_position")
        if not extended:
            return pos.address, pos.size
        first = m.item("present_current" if m.has("present_current") else "present_load")
        temp = m.item("present_temperature")
        return first.address, temp.address + temp.size - first.address

    def request_present(self, extended: bool = False) -> None:
        """Send the read now. With Protocol 2.0 and one table: a Fast Sync Read. An earlier
        answer nobody collected is dropped."""
        self._settle()
        self._answer = None
        self._extended = extended
        if self.protocol != 2.0 or not self.uniform:
            self._pending = "per_servo"
            return
        addr, length = self._block(extended)
        result = self._io(self.ph.syncReadTx, self.port, addr, length, list(self.ids),
                          len(self.ids), True)
        self.port.is_using = False  # the answer is collected later; nothing is sent meanwhile
        self._pending = "fast_sync_read" if result == _OK else None

    def collect_present(self) -> Present:
        if self._answer is not None:
            answer, self._answer = self._answer, None
            return answer
        method = self._pending
        self._pending = None
        raw: dict[int, tuple[int, bytes]] = {}
        if method == "fast_sync_read":
            raw = self._collect_fast()
            if len(raw) < len(self.ids):
                method = "sync_read"
                raw.update(self._sync_read({i for i in self.ids if i not in raw}))
        elif method is None and self.protocol == 2.0 and self.uniform:
            method = "sync_read"
            raw = self._sync_read(set(self.ids))
        missing = [i for i in self.ids if i not in raw]
        if missing:
            raw.update(self._per_servo(missing))
            method = method or "per_servo"
        return self._present(raw, method or "per_servo")

    def _collect_fast(self) -> dict[int, tuple[int, bytes]]:
        self.port.is_using = True
        addr, length = self._block(self._extended)
        packet, result = self._io(self.ph.rxPacket, self.port, True)
        out: dict[int, tuple[int, bytes]] = {}
        if result != _OK or len(packet) < 8:
            return out
        i = 8  # [ERR, ID, data…, CRC×2] per servo from here
        for _ in self.ids:
            if i + 2 + length > len(packet):
                break
            error, dxl_id = packet[i], packet[i + 1]
            if dxl_id not in self.by_id:
                break
            out[dxl_id] = (error, bytes(packet[i + 2: i + 2 + length]))
            i += length + 4
        return out

    def _sync_read(self, ids: set[int]) -> dict[int, tuple[int, bytes]]:
        """Sync Read, keeping every status packet that arrives (the SDK's group read gives up at
        the first silent servo)."""
        addr, length = self._block(self._extended)
        order = [i for i in self.ids if i in ids]
        result = self._io(self.ph.syncReadTx, self.port, addr, length, order, len(order), False)
        out: dict[int, tuple[int, bytes]] = {}
        if result != _OK:
            self.port.is_using = False
            return out
        for _ in order:
            packet, result = self._io(self.ph.rxPacket, self.port, False)
            if result != _OK:
                break
            dxl_id = packet[4]
            if dxl_id in ids and len(packet) >= 11 + length:
                out[dxl_id] = (packet[8], bytes(packet[9: 9 + length]))
            self.port.is_using = True
        self.port.is_using = False
        return out

    def _per_servo(self, ids: list[int]) -> dict[int, tuple[int, bytes]]:
        out = {}
        for dxl_id in ids:
            j = self.by_id[dxl_id]
            m = j.servo
            if self._extended and self.uniform:
                addr, length = self._block(True)
            else:
                it = m.item("present_position")
                addr, length = it.address, it.size
            data, result, error = self._io(self.ph.readTxRx, self.port, dxl_id, addr, length)
            if result == _OK and len(data) == length:
                out[dxl_id] = (error, bytes(data))
        return out

    def _present(self, raw: dict[int, tuple[int, bytes]], method: str) -> Present:
        if self.uniform and not self._extended:
            return self._present_positions(raw, method)
        positions = np.full(len(self.joints), np.nan)
        servos = {}
        for k, j in enumerate(self.joints):
            if j.id not in raw:
                continue
            error, data = raw[j.id]
            m = j.servo
            state = ServoState(j.id, j.name, error=error)
            base = m.item("present_position").address
            start = base if len(data) == m.item("present_position").size else self._block(
                True)[0]

            def field(item: str, signed: bool = True, _m=m, _d=data, _s=start) -> int | None:
                if not _m.has(item):
                    return None
                it = _m.item(item)
                off = it.address - _s
                if off < 0 or off + it.size > len(_d):
                    return None
                return int.from_bytes(_d[off: off + it.size], "little", signed=signed)

            ticks = field("present_position", signed=m.protocol == 2.0)
            if ticks is not None:
                state.position = float(m.ticks_to_rad(ticks, j.direction, j.offset))
                positions[k] = state.position
            vel = field("present_velocity")
            if vel is not None:
                state.velocity = j.direction * vel * m.velocity_unit_rpm * 2 * math.pi / 60
            cur = field("present_current")
            if cur is not None:
                state.current = cur * 2.69e-3
            temp = field("present_temperature", signed=False)
            if temp is not None:
                state.temperature = float(temp)
            servos[j.id] = state
        missing = [i for i in self.ids if i not in raw]
        return Present(self.clock(), positions, servos, missing, method)

    def _present_positions(self, raw: dict[int, tuple[int, bytes]], method: str) -> Present:
        """`_present` for the per-tick read of one table: positions only, converted at once."""
        signed = self.model.protocol == 2.0
        ticks = np.array([int.from_bytes(raw[j.id][1], "little", signed=signed)
                          if j.id in raw else np.nan for j in self.joints], dtype=float)
        positions = self._conv.angles(ticks)  # NaN where missing
        servos = {j.id: ServoState(j.id, j.name, position=angle, error=raw[j.id][0])
                  for j, angle in zip(self.joints, positions.tolist(), strict=True)
                  if j.id in raw}
        missing = [i for i in self.ids if i not in raw]
        return Present(self.clock(), positions, servos, missing, method)

    # --- writes -------------------------------------------------------------------------------
    def write_goals(self, angles: np.ndarray) -> None:
        """One Sync Write of every goal. Refuses (ValueError) anything non-finite or outside the
        configured ranges: nothing like that ever reaches a servo."""
        ticks = self._conv.ticks(self._conv.checked(angles))
        if not self.uniform:
            for j, t in zip(self.joints, ticks.tolist(), strict=True):
                self._write(j.id, "goal_position", t)
            return
        group = self._goals
        size = group.data_length
        for j, t in zip(self.joints, ticks.tolist(), strict=True):
            group.changeParam(j.id, list(t.to_bytes(size, "little")))
        self._settle()  # as late as it can be: the line is idle from the answer to the write
        result = self._io(group.txPacket)
        if result != _OK:
            raise BusError(f"sync write of goals: {self.ph.getTxRxResult(result)}")

    def torque(self, on: bool, ids: list[int] | None = None) -> None:
        for dxl_id in ids or self.ids:
            self._write(dxl_id, "torque_enable", int(on))

    def reboot(self, dxl_id: int) -> None:
        if self.protocol != 2.0:
            raise BusError("Protocol 1.0 servos have no Reboot instruction: power-cycle them")
        self._settle()
        for _ in range(_RETRIES):  # a lost status packet: rebooting again is harmless
            result, error = self._io(self.ph.reboot, self.port, dxl_id)
            if result == _OK:
                break
        self._check(result, error & 0x7F, f"servo {dxl_id}: reboot")
        time.sleep(0.05)  # the servo is back after ~ 30 ms

    def hardware_error(self, dxl_id: int) -> list[str]:
        j = self.by_id[dxl_id]
        if not j.servo.has("hardware_error_status"):
            return []
        return j.servo.decode_hardware_error(self._read(dxl_id, "hardware_error_status"))
