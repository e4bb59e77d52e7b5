"""The physics backend: the robot simulated in MuJoCo behind the same Bus interface."""

from robotd.bus.sim.bus import SimBus
from robotd.bus.sim.mjcf import build_mjcf
from robotd.bus.sim.world import SimSample, SimWorld
from robotd.model.actuators import ActuatorFigures, actuator_figures

__all__ = ["ActuatorFigures", "SimBus", "SimSample", "SimWorld", "actuator_figures",
           "build_mjcf"]
