"""Servo models as data: one YAML file per model in `servos/`, control tables shared by family.

Units inside robotd are SI and radians; ticks exist only here, at the bus edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np
import yaml


@dataclass(frozen=True)
class Item:
    """One control-table item."""

    address: int
    size: int
    writable: bool
    eeprom: bool


@dataclass(frozen=True)
class ServoModel:
    name: str
    model_number: int
    protocol: float
    items: dict[str, Item]
    resolution_ticks: int
    resolution_span_deg: float
    center_ticks: int
    position_min_ticks: int
    position_max_ticks: int
    velocity_unit_rpm: float
    max_speed_rpm: float
    stall_torque_nm: float
    nominal_voltage: float
    hardware_error_bits: dict[int, str]
    baud_codes: dict[int, int]
    position_mode: int | None
    speed_item: str = "profile_velocity"  # the servo's own speed limit toward its goal
    speed_max_units: int = 32767  # its largest value (0 means no limit)
    time_based_profile_bit: int | None = None  # Drive Mode bit making speed_item a time [ms]
    sim_armature: float = 0.0  # kg·m², reflected rotor inertia (simulation only)
    sim_saturation_error: float = 0.2  # rad: error at which the position gain saturates (sim)

    @property
    def sim_kp(self) -> float:
        """Simulated position gain [N·m/rad]: stall torque reached at the saturation error."""
        return self.stall_torque_nm / self.sim_saturation_error

    @property
    def sim_damping(self) -> float:
        """Simulated back-EMF damping [N·m·s/rad]: a DC motor's torque falls linearly from stall
        to zero at the no-load speed."""
        return self.stall_torque_nm / self.max_speed

    @property
    def ticks_per_rad(self) -> float:
        return self.resolution_ticks / math.radians(self.resolution_span_deg)

    @property
    def max_speed(self) -> float:
        """No-load speed in rad/s."""
        return self.max_speed_rpm * 2 * math.pi / 60

    @property
    def speed_unit(self) -> float:
        """rad/s of one unit of velocity registers (Profile Velocity, Moving Speed)."""
        return self.velocity_unit_rpm * 2 * math.pi / 60

    def speed_units(self, rad_s: float | None) -> int:
        """`speed_item`'s value for a speed limit [rad/s]: rounded down (never faster than
        asked), at least 1 (0 means no limit), at most the no-load speed. None or ≤ 0: 0, goals
        followed directly."""
        if rad_s is None or not rad_s > 0:
            return 0
        top = min(self.speed_max_units, max(1, int(self.max_speed_rpm / self.velocity_unit_rpm)))
        if not math.isfinite(rad_s):
            return top
        return max(1, min(top, int(rad_s / self.speed_unit)))

    def item(self, name: str) -> Item:
        try:
            return self.items[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control-table item {name!r}") from None

    def has(self, name: str) -> bool:
        return name in self.items

    def reachable(self, direction: int, offset: float) -> tuple[float, float]:
        """Joint-angle interval [rad] the servo can reach in position mode."""
        a = self.ticks_to_rad(self.position_min_ticks, direction, offset)
        b = self.ticks_to_rad(self.position_max_ticks, direction, offset)
        return (min(a, b), max(a, b))

    def rad_to_ticks(self, angle: np.ndarray | float, direction: int = 1,
                     offset: float = 0.0) -> np.ndarray | int:
        """Joint angle [rad] → goal ticks, rounded and clipped to the position range."""
        raw = np.rint(self.center_ticks + direction * (np.asarray(angle) - offset)
                      * self.ticks_per_rad)
        ticks = np.clip(raw, self.position_min_ticks, self.position_max_ticks).astype(np.int64)
        return int(ticks) if ticks.ndim == 0 else ticks

    def ticks_to_rad(self, ticks: np.ndarray | int, direction: int = 1,
                     offset: float = 0.0) -> np.ndarray | float:
        angle = offset + direction * (np.asarray(ticks, dtype=float) - self.center_ticks) \
            / self.ticks_per_rad
        return float(angle) if np.ndim(angle) == 0 else angle

    def decode_hardware_error(self, value: int) -> list[str]:
        return [text for bit, text in sorted(self.hardware_error_bits.items()) if value >> bit & 1]


def _normalise(name: str) -> str:
    return name.upper().replace(" ", "").replace("_", "-")


def _data(name: str) -> dict:
    return yaml.safe_load(resources.files("robotd.bus.servos").joinpath(name).read_text())


@cache
def _table(name: str) -> dict:
    return _data(f"table_{name}.yaml")


@cache
def servo_models() -> dict[str, ServoModel]:
    """Every known servo model by canonical name."""
    out = {}
    for entry in sorted(resources.files("robotd.bus.servos").iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".yaml") or entry.name.startswith("table_"):
            continue
        d = yaml.safe_load(entry.read_text())
        table = _table(d["table"])
        items = {k: Item(a, s, acc == "RW", a < table["eeprom_end"])
                 for k, (a, s, acc) in table["items"].items()}
        for absent in d.get("absent_items", []):
            del items[absent]
        for old, new in d.get("renamed_items", {}).items():
            items[new] = items.pop(old)
        out[d["name"]] = ServoModel(
            name=d["name"], model_number=int(d["model_number"]), protocol=float(d["protocol"]),
            items=items, resolution_ticks=int(d["resolution_ticks"]),
            resolution_span_deg=float(d["resolution_span_deg"]),
            center_ticks=int(d["center_ticks"]), position_min_ticks=int(d["position_min_ticks"]),
            position_max_ticks=int(d["position_max_ticks"]),
            velocity_unit_rpm=float(d["velocity_unit_rpm"]),
            max_speed_rpm=float(d["max_speed_rpm"]), stall_torque_nm=float(d["stall_torque_nm"]),
            nominal_voltage=float(d["nominal_voltage"]),
            hardware_error_bits={int(k): v for k, v in table["hardware_error_bits"].items()},
            baud_codes={int(k): int(v) for k, v in table["baud_codes"].items()},
            position_mode=table["position_mode"],
            speed_item=table["speed_item"], speed_max_units=int(table["speed_max_units"]),
            time_based_profile_bit=table["time_based_profile_bit"],
            sim_armature=float(d["sim_armature_kgm2"]),
            sim_saturation_error=math.radians(float(d["sim_saturation_error_deg"])),
        )
    return out


def find_servo_model(name: str) -> ServoModel | None:
    """Look a model up by name, ignoring case and spaces ('mx-28 (2.0)' finds 'MX-28(2.0)')."""
    key = _normalise(name)
    for model in servo_models().values():
        if _normalise(model.name) == key:
            return model
    return None


def servo_model_by_number(number: int) -> ServoModel | None:
    return next((m for m in servo_models().values() if m.model_number == number), None)
