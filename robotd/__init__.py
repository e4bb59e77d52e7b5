"""robotd: physically consistent whole-body motion for Dynamixel robots."""

__version__ = "0.1.0"
