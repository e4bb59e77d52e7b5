"""Robot models: the Pinocchio model built from a config, with joints, servos and contacts."""

from robotd.model.robot import Contact, Joint, Robot, load_robot

__all__ = ["Contact", "Joint", "Robot", "load_robot"]
