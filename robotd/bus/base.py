"""The bus interface every backend implements (real Dynamixel, mock, simulation)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from robotd.errors import UserError


class BusError(UserError):
    """A bus problem the user can act on (port missing or in use, servo missing or wrong)."""


class BusGone(BusError):
    """The port vanished under us (USB unplugged); reopening may bring it back."""


@dataclass
class ServoState:
    """What a servo reported, SI units. None where not read this time."""

    id: int
    joint: str
    position: float | None = None  # rad (joint angle, after direction and offset)
    velocity: float | None = None  # rad/s
    current: float | None = None  # A (or load in % of max for servos without current sensing)
    temperature: float | None = None  # °C
    voltage: float | None = None  # V
    error: int = 0  # status error byte (bit 7: alert, read hardware_error_status)
    hardware_error: list[str] = field(default_factory=list)


@dataclass
class Present:
    """One read of the present state."""

    t: float  # monotonic time of the read [s]
    positions: np.ndarray  # rad per configured joint (config order); NaN where missing
    servos: dict[int, ServoState]
    missing: list[int]  # ids that did not answer
    method: str = ""  # fast_sync_read, sync_read, per_servo, bulk_read

    @property
    def complete(self) -> bool:
        return not self.missing

    @property
    def alerts(self) -> list[int]:
        return [i for i, s in self.servos.items() if s.error & 0x80]


class Bus(ABC):
    """One Dynamixel bus. Joint angles in, joint angles out: ticks exist only behind this."""

    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def close(self) -> None: ...

    @abstractmethod
    def ping_all(self) -> dict[int, int]:
        """id → model number for every configured servo; BusError naming any missing or of the
        wrong model."""

    @abstractmethod
    def configure(self, watchdog: float | None = None,
                  profile_velocity: float | None = None) -> None:
        """Position mode, Return Delay Time, position limits from the configured ranges, optional
        Bus Watchdog [s], and each servo's own speed limit: `profile_velocity` [rad/s] (Profile
        Velocity on Protocol 2.0, Moving Speed on 1.0), or None: goals followed directly.
        Written before torque-on, so a servo that has far to go gets there at that speed."""

    @abstractmethod
    def set_profile_velocity(self, rad_s: float | None) -> None:
        """Each servo's own speed limit [rad/s] toward its goal; None: goals followed directly
        (what streaming needs: the goals themselves are paced by the loop)."""

    @abstractmethod
    def request_present(self, extended: bool = False) -> None:
        """Send the read request now; `collect_present` picks the answer up (next tick)."""

    @abstractmethod
    def collect_present(self) -> Present: ...

    def read_present(self, extended: bool = False) -> Present:
        self.request_present(extended)
        return self.collect_present()

    @abstractmethod
    def write_goals(self, angles: np.ndarray) -> None:
        """Goal positions [rad] for every configured joint (config order), one packet."""

    @abstractmethod
    def torque(self, on: bool, ids: list[int] | None = None) -> None: ...

    @abstractmethod
    def reboot(self, dxl_id: int) -> None: ...

    @abstractmethod
    def hardware_error(self, dxl_id: int) -> list[str]:
        """Decoded Hardware Error Status of one servo (empty when fine)."""
