"""The simulated robot behind the Bus interface, so the daemon runs unchanged on it.

Servos behave like Dynamixels in position mode: goals and present positions pass through the
servo's own tick resolution (the same conversion as the real bus), goals outside the configured
ranges or non-finite are refused, torque off leaves a joint limp. Time comes from the loop's
clock: the physics is advanced to `clock.now()` at every read and write, in real time under
`robotd run --sim`, as fast as it computes under `robotd simulate` (a virtual clock).
"""

from __future__ import annotations

import numpy as np

from robotd.bus.base import Bus, BusError, Present, ServoState
from robotd.bus.goals import JointTicks
from robotd.bus.sim.world import SimWorld
from robotd.daemon.clock import Clock
from robotd.model.robot import Robot


class SimBus(Bus):
    def __init__(self, robot: Robot, clock: Clock | None = None, world: SimWorld | None = None):
        self.robot = robot
        self.world = world or SimWorld(robot)
        self.clock = clock or Clock()
        self.joints = self.world.joints
        self.ids = [j.id for j in self.joints]
        self.index = {j.id: k for k, j in enumerate(self.joints)}
        self._open = False
        self._t0 = 0.0
        self._pending = False
        self._extended = False
        self._conv = JointTicks(self.joints)

    def _now(self) -> float:
        self._require_open()
        t = self.clock.now() - self._t0
        self.world.advance(t)
        return t

    def _require_open(self) -> None:
        if not self._open:
            raise BusError("the simulated bus is not open")

    # --- Bus ------------------------------------------------------------------------------------
    def open(self) -> None:
        if not self._open:
            self._t0 = self.clock.now() - self.world.time
            self._open = True

    def close(self) -> None:
        self._open = False

    def ping_all(self) -> dict[int, int]:
        self._require_open()
        return {j.id: j.servo.model_number for j in self.joints}

    def configure(self, watchdog: float | None = None) -> None:
        self._require_open()

    def request_present(self, extended: bool = False) -> None:
        self._require_open()
        self._pending, self._extended = True, extended

    def collect_present(self) -> Present:
        if not self._pending:
            raise BusError("collect_present without a request")
        self._pending = False
        self._now()
        positions = self._conv.quantise(self.world.positions())
        if self._extended:
            vel, tau = self.world.velocities(), self.world.torques()
            servos = {j.id: ServoState(j.id, j.name, float(positions[k]), float(vel[k]),
                                       current=float(tau[k]), temperature=35.0, voltage=12.0)
                      for k, j in enumerate(self.joints)}
        else:
            servos = {j.id: ServoState(j.id, j.name, float(positions[k]))
                      for k, j in enumerate(self.joints)}
        return Present(self.clock.now(), positions, servos, [], "simulation")

    def write_goals(self, angles: np.ndarray) -> None:
        angles = self._conv.checked(angles)
        self._now()
        self.world.set_goals(self._conv.quantise(angles))

    def torque(self, on: bool, ids: list[int] | None = None) -> None:
        self._now()
        mask = np.zeros(len(self.joints), dtype=bool)
        for dxl_id in ids or self.ids:
            mask[self.index[dxl_id]] = True
        self.world.set_torque(on, mask)

    def reboot(self, dxl_id: int) -> None:
        self._require_open()
        if dxl_id not in self.index:
            raise BusError(f"servo {dxl_id}: not on this bus")
        self.world.set_torque(False, np.array([j.id == dxl_id for j in self.joints]))

    def hardware_error(self, dxl_id: int) -> list[str]:
        self._require_open()
        return []
