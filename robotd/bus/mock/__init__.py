"""The byte-level mock bus: virtual servos that speak Dynamixel Protocol 2.0 and 1.0."""

from robotd.bus.mock.bus import Faults, MockBus, Window
from robotd.bus.mock.port import MockPort, SteppingClock
from robotd.bus.mock.servo import VirtualServo

__all__ = ["Faults", "MockBus", "MockPort", "SteppingClock", "VirtualServo", "Window"]
