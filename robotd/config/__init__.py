"""The YAML robot config: schema (dataclasses), loading and cross-checks."""

from robotd.config.load import load_config
from robotd.config.schema import RobotConfig

__all__ = ["RobotConfig", "load_config"]
