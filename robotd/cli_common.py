"""Helpers shared by the `robotd` subcommands (cli.py) and `robotd run` (daemon/run.py)."""

from __future__ import annotations

from pathlib import Path

from robotd.choreography import Choreography, load_choreography
from robotd.errors import UserError
from robotd.model.robot import Robot


def choreography_for(robot: Robot, path: str | None) -> Choreography:
    """The choreography a command runs: PATH, else the config's `choreography`, else standing."""
    if path is None and robot.config.choreography is not None:
        path = str((robot.path.parent / robot.config.choreography).resolve())
    if path is None:
        return Choreography("stand", 5.0, [])
    if not Path(path).is_file():
        raise UserError(f"{path}: file not found")
    return load_choreography(path, robot)


def need_mujoco() -> None:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise UserError("the simulation needs MuJoCo: pip install 'robotd[sim]'") from None
