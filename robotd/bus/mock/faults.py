"""The faults a mock bus plays: silent servos, overloads, a vanishing bus, late pings, short
and corrupt replies, delays."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Window:
    start: float  # s since the bus started, or since the first torque-on (`after_torque`)
    duration: float = float("inf")
    after_torque: bool = False

    def covers(self, t: float, torque_at: float | None = None) -> bool:
        """`t`, `torque_at`: s since the bus started; `torque_at` when a servo's torque first
        came on (None: not yet, and a window counted from it has not begun)."""
        if self.after_torque:
            if torque_at is None:
                return False
            t -= torque_at
        return self.start <= t < self.start + self.duration


@dataclass
class Faults:
    """What can go wrong, settable from flags or from tests."""

    silent: dict[int, list[Window]] = field(default_factory=dict)  # id → when it stops answering
    corrupt_fraction: float = 0.0  # share of reply bytes flipped
    delay: float = 0.0  # s added before every reply
    overload: dict[int, float] = field(default_factory=dict)  # id → time of an overload shutdown
    overload_after_torque: set[int] = field(default_factory=set)  # … counted from torque-on
    vanish: list[Window] = field(default_factory=list)  # the whole bus gone (pty closed)
    # id → (s, count): that servo's ping replies come this late, the first `count` (0: all)
    late_ping: dict[int, tuple[float, int]] = field(default_factory=dict)
    short_reads: float = 0.0  # share of replies cut short (a random tail lost) before torque-on
    # id → ticks: once its torque was on, whenever it is off a person moves that servo there
    # (teach by hand)
    hand: dict[int, float] = field(default_factory=dict)
    # id → s: … from this time on, whether its torque was ever on or not (a leader arm)
    hand_from: dict[int, float] = field(default_factory=dict)
    hand_after_torque: set[int] = field(default_factory=set)  # … counted from the first
    # Torque Enable write (on or off) it receives
    hand_after_read: set[int] = field(default_factory=set)  # … or from the host's first group
    # read of it (`--hand ID:TICKS:@START`)
    # id → ticks: an object the servo's shaft cannot pass (a gripper closing on it), see
    # `VirtualServo.obstacle`
    grip: dict[int, float] = field(default_factory=dict)

    def is_silent(self, dxl_id: int, t: float, torque_at: float | None = None) -> bool:
        return any(w.covers(t, torque_at) for w in self.silent.get(dxl_id, []))

    def vanished(self, t: float, torque_at: float | None = None) -> bool:
        return any(w.covers(t, torque_at) for w in self.vanish)

    def overload_due(self, dxl_id: int, t: float, torque_at: float | None = None) -> bool:
        at = self.overload[dxl_id]
        if dxl_id in self.overload_after_torque:
            return torque_at is not None and t - torque_at >= at
        return t >= at
