"""The servo models: one YAML data file per Dynamixel model and the control tables they share,
here beside the code that reads them (`robotd.servos.model`).

Leaf package: imports nothing of robotd (the buses, the config loader and the robot model all
use it)."""
