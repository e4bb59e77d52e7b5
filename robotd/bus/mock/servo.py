"""A virtual Dynamixel: its control table (from the model data), access rules and motion."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from robotd.servos.model import ServoModel

# Status error codes (low 7 bits of the status packet's error byte, Protocol 2.0).
RESULT_FAIL, INSTRUCTION_ERROR, CRC_ERROR, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, ACCESS = range(1, 8)
ALERT = 0x80
OVERLOAD_BIT = 5
FIRMWARE = 46
HAND_SPEED = 1.0  # rad/s: how fast a person moves a limp joint (`VirtualServo.hand_to`)
CURRENT_TIME = 0.05  # s: how fast the current of a blocked servo rises (`VirtualServo.obstacle`)
STALL_OVERLOAD = 3.0  # s blocked at stall current (position mode) before an overload shutdown
FREE_CURRENT = 0.05  # share of the limit a free shaft draws

# Protocol 1.0 status error bits.
P1_ANGLE_LIMIT, P1_RANGE, P1_CHECKSUM, P1_OVERLOAD, P1_INSTRUCTION = 0x02, 0x08, 0x10, 0x20, 0x40


@dataclass
class VirtualServo:
    """One servo. `position` is the shaft position in ticks (a float: motion is continuous)."""

    id: int
    model: ServoModel
    baud_code: int
    position: float
    goal_stale: int
    time_constant: float = 0.02  # s, first-order lag of the position loop
    table: bytearray = field(init=False)
    defaults: bytes = field(init=False)
    last_update: float | None = None  # time of the last update (None: never)
    velocity: float = 0.0  # ticks/s
    pending: tuple[int, bytes] | None = None  # reg write waiting for action
    watchdog_deadline: float | None = None
    p1_error: int = 0  # Protocol 1.0 has no error register: the status error bits
    move_from: float = 0.0  # ticks: where the shaft was when the goal last changed
    # A person's hand (`Faults.hand`, teach by hand): while the torque is off, after it was on
    # once, the shaft is moved to these ticks at HAND_SPEED.
    hand_to: float | None = None
    hand_from: float | None = None  # … or from this time on [s], torque on before or not
    hand_after: float | None = None  # … or this long [s] after its first Torque Enable write
    hand_after_read: float | None = None  # … or this long [s] after the host's first group
    # read of it (a Sync, Fast Sync or Bulk Read: a follower's loop began reading its leader)
    was_on: bool = False  # the torque came on at least once
    # An object at these ticks (`Faults.grip`): the shaft stops there when its goal is beyond
    # it. Blocked, the current rises (CURRENT_TIME) to the Goal Current in current-based position
    # mode; in position mode to the Current Limit (stall), and after STALL_OVERLOAD s of that the
    # servo shuts down with an overload error, as a real one does.
    obstacle: float | None = None
    current: float = 0.0  # units of present_current, signed
    blocked_for: float = 0.0  # s blocked at stall current in position mode

    def __post_init__(self) -> None:
        m = self.model
        self._vmax = m.max_speed * m.ticks_per_rad  # ticks/s
        self._has_speed = m.has(m.speed_item)
        self._vel_scale = 60 / (m.ticks_per_rad * 2 * math.pi) / m.velocity_unit_rpm
        self._items = dict(m.items)
        size = max(i.address + i.size for i in m.items.values()) + 1
        self.table = bytearray(size)
        self.set("model_number", m.model_number)
        self.set("firmware_version", FIRMWARE)
        self.set("id", self.id)
        self.set("baud_rate", self.baud_code)
        self.set("return_delay_time", 250)
        if m.has("min_position_limit"):  # X series, MX(2.0)
            factory = {"operating_mode": m.position_mode or 3,
                       "max_position_limit": m.position_max_ticks,
                       "min_position_limit": m.position_min_ticks,
                       "velocity_limit": int(m.max_speed_rpm / m.velocity_unit_rpm),
                       "temperature_limit": 80, "shutdown": 52, "status_return_level": 2}
        else:  # 1.0-style tables: AX, MX(1.0), and the XL-320 (Protocol 2.0, Control Mode)
            factory = {"operating_mode": m.position_mode,
                       "cw_angle_limit": m.position_min_ticks,
                       "ccw_angle_limit": m.position_max_ticks, "status_return_level": 2,
                       "max_torque": 1023, "torque_limit": 1023}
        factory["present_input_voltage"] = int(m.nominal_voltage * 10)
        if m.has("current_limit"):  # the mock's stall current: 3.2 A (the XM430's 1193 units)
            factory["current_limit"] = factory["goal_current"] = int(3209 / m.current_unit_ma)
        for item, value in factory.items():
            if value is not None and m.has(item):
                self.set(item, value)
        self.set("present_temperature", 31)
        self.set("goal_position", self.goal_stale)  # a stale goal, so a start-up jump would show
        self.sync_present()
        self.defaults = bytes(self.table)

    # --- raw table ------------------------------------------------------------------------
    def get(self, item: str) -> int:
        it = self._items[item]
        raw = int.from_bytes(self.table[it.address: it.address + it.size], "little")
        if item in _SIGNED and raw >= 1 << (8 * it.size - 1):
            raw -= 1 << (8 * it.size)
        return raw

    def set(self, item: str, value: int) -> None:
        it = self._items[item]
        self.table[it.address: it.address + it.size] = (int(value) % (1 << (8 * it.size))
                                                       ).to_bytes(it.size, "little")

    def has(self, item: str) -> bool:
        return self.model.has(item)

    @property
    def torque(self) -> bool:
        return bool(self.table[self.model.item("torque_enable").address])

    @property
    def hardware_error(self) -> int:
        return self.get("hardware_error_status") if self.has("hardware_error_status") else \
            self.p1_error

    def alert(self) -> int:
        return ALERT if self.model.protocol == 2.0 and self.hardware_error else 0

    # --- motion ---------------------------------------------------------------------------
    def update(self, now: float) -> None:
        """Advance the shaft to `now`: toward the goal at the servo's speed with a first-order lag
        while torque is on; stays put when off."""
        dt = now - self.last_update if self.last_update is not None else 0.0
        self.last_update = now
        if self.watchdog_deadline is not None and now > self.watchdog_deadline:
            self.set("bus_watchdog", 0xFF)  # expired: stop, goals become read-only
            self.watchdog_deadline = None
            self.set("goal_position", int(round(self.position)))
        if dt <= 0:
            return
        if not self.torque:
            moved_by_hand = self.was_on or (self.hand_from is not None and now >= self.hand_from)
            if self.hand_to is not None and moved_by_hand and self.position != self.hand_to:
                step = HAND_SPEED * self.model.ticks_per_rad * dt
                moved = max(-step, min(step, self.hand_to - self.position))
                self.position += moved
                self.velocity = moved / dt
                self.sync_present()
            elif self.velocity:
                self.velocity = 0.0
                self.sync_present()
            return
        else:
            goal = self.get("goal_position")
            vmax = min(self._vmax, self.speed_limit(goal))
            err = goal - self.position
            step = err * (1.0 - math.exp(-dt / self.time_constant))
            step = max(-vmax * dt, min(vmax * dt, step))
            blocked = self._blocked(step, goal)
            if blocked is not None:
                step = blocked - self.position
            self.position += step
            self.velocity = step / dt
            self._drive_current(dt, goal, blocked is not None)
        self.sync_present()

    def _blocked(self, step: float, goal: float) -> float | None:
        """Where the obstacle stops this step (None: it does not): a shaft moving toward a goal
        beyond the object stops on it."""
        x = self.obstacle
        if x is None:
            return None
        if (self.position - x) * (goal - x) < 0 or self.position == x != goal:
            end = self.position + step
            if (end - x) * (self.position - x) <= 0:
                return x
        return None

    def _drive_current(self, dt: float, goal: float, blocked: bool) -> None:
        """present_current: a blocked shaft's rises toward the Goal Current (current-based
        position mode) or the Current Limit; a free one draws a little."""
        m = self.model
        if not m.has("present_current") or not m.has("current_limit"):
            return
        limit = float(self.get("current_limit")) or 1.0
        mode_current = m.current_position_mode is not None and \
            self.get("operating_mode") == m.current_position_mode
        cap = min(float(self.get("goal_current")), limit) if mode_current else limit
        sign = 1.0 if goal >= self.position else -1.0
        target = sign * cap if blocked else sign * FREE_CURRENT * limit * min(
            1.0, abs(goal - self.position) / 20.0)
        self.current += (target - self.current) * (1.0 - math.exp(-dt / CURRENT_TIME))
        self.set("present_current", int(round(self.current)))
        if blocked and not mode_current:
            self.blocked_for += dt
            if self.blocked_for >= STALL_OVERLOAD:
                self.overload()
        else:
            self.blocked_for = 0.0

    def speed_limit(self, goal: float) -> float:
        """The servo's own speed limit toward `goal` [ticks/s]: Profile Velocity (Protocol 2.0)
        or Moving Speed (1.0), 0 = none. With a time-based profile (Drive Mode bit 2 on X
        series) the register is the duration of the move [ms] from where it began."""
        m = self.model
        units = self.get(m.speed_item) if self._has_speed else 0
        if not units:
            return math.inf
        bit = m.time_based_profile_bit
        if bit is not None and self.has("drive_mode") and self.get("drive_mode") >> bit & 1:
            return max(abs(goal - self.move_from), 1.0) / (units / 1000)
        return units * m.speed_unit * m.ticks_per_rad

    def sync_present(self) -> None:
        ticks = int(round(self.position))
        self.set("present_position", ticks)
        if self.model.has("present_velocity"):  # X series, MX(2.0): signed velocity
            self.set("present_velocity", int(round(self.velocity * self._vel_scale)))
            self.set("moving", int(abs(self.velocity) > 1.0))
        else:  # 1.0-style tables (AX, MX(1.0), the XL-320): unsigned speed
            self.set("present_speed", min(1023, int(abs(self.velocity) * 60 / (
                self.model.ticks_per_rad * 2 * math.pi) / self.model.velocity_unit_rpm)))
            self.set("moving", int(abs(self.velocity) > 1.0))

    # --- access rules ---------------------------------------------------------------------
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if address < 0 or length < 0 or address + length > len(self.table):
            return ACCESS, b""
        return 0, bytes(self.table[address: address + length])

    def write(self, address: int, data: bytes, now: float) -> tuple[int, list[tuple[str, int]]]:
        """Write raw bytes with the servo's rules. Returns (error code, [(item, new value)])."""
        m = self.model
        end = address + len(data)
        if address < 0 or end > len(self.table) or not data:
            return ACCESS if data else DATA_LENGTH, []
        touched = _touched(m, address, end)
        if not touched:
            return ACCESS, []
        for _name, it in touched:
            if not it.writable:
                return ACCESS, []
            if it.eeprom and self.torque:
                return ACCESS, []  # EEPROM is writable only with torque off
        new = bytearray(self.table)
        new[address:end] = data
        limit = self._check_limits(new)
        if limit:
            return limit, []
        if self.has("bus_watchdog") and self.get("bus_watchdog") == 0xFF and any(
                name.startswith("goal_") for name, _ in touched):
            return ACCESS, []  # after a watchdog expiry the goals are read-only
        self.table[:] = new
        changes = []
        for name, _it in touched:
            value = self.get(name)
            changes.append((name, value))
            if name == "torque_enable" and self.hand_after is not None and \
                    self.hand_from is None:
                self.hand_from = now + self.hand_after  # a leader's host turned it off
            if name == "torque_enable" and value:
                self.last_update = now
                self.was_on = True
            if name == "goal_position":
                self.move_from = self.position
            if name == "bus_watchdog":
                self.watchdog_deadline = now + value * 0.02 if 0 < value < 0xFF else None
            if name.startswith("goal_") and self.watchdog_deadline is not None:
                self.watchdog_deadline = now + self.get("bus_watchdog") * 0.02
        if self.hardware_error and self.torque:
            self.set("torque_enable", 0)  # a shut-down servo does not take torque until reboot
            return RESULT_FAIL if m.protocol == 2.0 else P1_OVERLOAD, changes
        return 0, changes

    def _check_limits(self, new: bytearray) -> int:
        m = self.model
        goal_it = m.item("goal_position")
        goal = int.from_bytes(new[goal_it.address: goal_it.address + goal_it.size], "little")
        if m.has("min_position_limit"):  # X series, MX(2.0): 4-byte signed limits
            lo_it, hi_it = m.item("min_position_limit"), m.item("max_position_limit")
            lo = int.from_bytes(new[lo_it.address: lo_it.address + 4], "little", signed=True)
            hi = int.from_bytes(new[hi_it.address: hi_it.address + 4], "little", signed=True)
            goal = int.from_bytes(new[goal_it.address: goal_it.address + 4], "little",
                                  signed=True)
            if goal != self.get("goal_position") and not lo <= goal <= hi:
                return DATA_LIMIT
        elif goal != self.get("goal_position") and not (
                m.position_min_ticks <= goal <= m.position_max_ticks):
            return DATA_LIMIT if m.protocol == 2.0 else P1_RANGE
        return 0

    # --- events ---------------------------------------------------------------------------
    def overload(self) -> None:
        """Overload shutdown: torque drops, the error register and alert bit are set."""
        if self.has("hardware_error_status"):
            self.set("hardware_error_status", self.get("hardware_error_status") | 1 << OVERLOAD_BIT)
        else:
            self.p1_error = P1_OVERLOAD
        self.set("torque_enable", 0)

    def reboot(self, now: float) -> None:
        """As after power-up: RAM back to defaults (torque off, errors cleared), EEPROM kept."""
        eeprom_end = min(it.address for it in self.model.items.values() if not it.eeprom)
        self.table[eeprom_end:] = self.defaults[eeprom_end:]
        self.set("goal_position", int(round(self.position)))
        self.p1_error = 0
        self.watchdog_deadline = None
        self.velocity = 0.0
        self.last_update = now
        self.sync_present()


_TOUCHED: dict[tuple[int, int, int], tuple] = {}


def _touched(model: ServoModel, address: int, end: int) -> tuple:
    """Control-table items a write of [address, end) touches (cached per model and span)."""
    key = (id(model), address, end)
    hit = _TOUCHED.get(key)
    if hit is None:
        hit = _TOUCHED[key] = tuple((name, it) for name, it in model.items.items()
                                    if it.address < end and address < it.address + it.size)
    return hit


_SIGNED = {"present_velocity", "present_current", "present_load", "goal_velocity",
           "goal_current", "homing_offset", "goal_position", "present_position",
           "max_position_limit", "min_position_limit", "present_pwm"}
