"""What drives each joint, in SI units: the servo model's figures as a position actuator (gain,
torque limit, back-EMF damping, rotor inertia, dry friction), with the config's overrides.

The simulation builds its actuators from these figures, and the goals lead the planned angles
by the deflection these servos show under load (`robotd/compliance.py`): one source for both, so
a config describes its servos once.
"""

from __future__ import annotations

from dataclasses import dataclass

from robotd.model.robot import Joint, Robot


@dataclass(frozen=True)
class ActuatorFigures:
    """A position servo, SI units: torque = clip(kp (goal − q), ± torque) − damping q̇."""

    kp: float  # N·m/rad
    torque: float  # N·m, limit of the position actuator
    damping: float  # N·m·s/rad
    armature: float  # kg·m²
    frictionloss: float  # N·m


def actuator_figures(robot: Robot, joint: Joint) -> ActuatorFigures:
    """The servo model's figures (ServoModel.sim_kp, sim_damping, sim_armature) with the config's
    `sim.actuator` overrides, and over those its `sim.joints` ones for this joint."""
    servo, sim = joint.servo, robot.config.sim
    values = {"kp": servo.sim_kp, "torque": servo.stall_torque_nm, "damping": servo.sim_damping,
              "armature": servo.sim_armature, "frictionloss": 0.0075 * servo.stall_torque_nm}
    for over in (sim.actuator, sim.joints.get(joint.name)):
        if over is not None:
            values.update({k: getattr(over, k) for k in values if getattr(over, k) is not None})
    return ActuatorFigures(**values)
