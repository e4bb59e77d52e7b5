"""Following a leader arm's tool with a robot of another build (`robotd run --leader` when the two
share no joint, or when the follower's config says `leader.follow: tool`).

The leader's tool position comes from its joint readings by forward kinematics on the leader's
own model (Pinocchio), in the leader's base frame (`ToolKinematics`). Its displacement from where
it was when following began, scaled and with its axes mapped (`ToolMapping`, the follower config's
`leader.scale` and `leader.axes`: by default x forward, y left, z up in both), is added to where
one Cartesian track of the follower's choreography was then (`follow_track`: a position or pose
track, or a position track added on a frame), and the daemon hands the sum to that track as a
live target (`Motion.set_target`, the socket's `target`). `Pacer` keeps that target from moving
faster than `leader.max_speed`: a noisy or jumping leader never makes the follower's hand jump.

A target the follower cannot reach is no fault: the solver makes the track give way, and the
consistency check keeps every tick physical (the track gives way, never a contact).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robotd.choreography import Choreography
from robotd.core.errors import UserError
from robotd.model.robot import Robot, frame_names
from robotd.motion.motion import base_frame
from robotd.solver.tracks import Gains, Track, registry
from robotd.solver.tracks.kind import Section
from robotd.solver.trajectory import Trajectory

AXES = {"x": 0, "y": 1, "z": 2}
# The kinds whose first three values are a frame's position (the world frame's x, y, z).
POSITION_KINDS = ("position", "pose")


def axes_matrix(axes: Sequence[str]) -> np.ndarray:
    """The signed permutation M with follower = M · leader: row i takes the leader axis that
    `axes[i]` names (`x`, `-y`, …) for the follower's axis i."""
    m = np.zeros((3, 3))
    for i, axis in enumerate(axes):
        m[i, AXES[axis.lstrip("-")]] = -1.0 if axis.startswith("-") else 1.0
    return m


@dataclasses.dataclass(frozen=True)
class ToolMapping:
    """A displacement of the leader's tool (m, in its base frame) as the follower's (m, in its
    world frame): its axes mapped (`matrix`, `axes_matrix`) and scaled."""

    matrix: np.ndarray
    scale: float = 1.0

    @classmethod
    def from_axes(cls, axes: Sequence[str], scale: float = 1.0) -> ToolMapping:
        return cls(axes_matrix(axes), float(scale))

    def __call__(self, displacement: np.ndarray) -> np.ndarray:
        return self.scale * (self.matrix @ np.asarray(displacement, dtype=float))


class ToolKinematics:
    """The leader's tool position in its base frame from its servo joints' positions (forward
    kinematics with Pinocchio on the leader's model; the joints not read at the leader's initial
    pose). `joints`: the names of the readings' joints, in their order."""

    def __init__(self, robot: Robot, tool: str, joints: Sequence[str]):
        names = frame_names(robot.model)
        self.frame_id = robot.frame_id(tool) if tool in names else -1
        if self.frame_id < 0:
            raise UserError(f"{robot.path}: no frame {tool!r} for the leader's tool (the "
                            f"follower's leader.tool; expected one of the leader's frames: "
                            f"{', '.join(n for n in names if n != 'universe')})")
        self.tool = tool
        self.model = robot.model
        self.data = robot.model.createData()
        by_name = {j.name: j.idx_q for j in robot.joints + robot.passive}
        self.read = np.array([k for k, n in enumerate(joints) if n in by_name], dtype=int)
        self.idx_q = np.array([by_name[joints[k]] for k in self.read], dtype=int)
        self.q = robot.q0.copy()
        self.base = None if robot.fixed_base else base_frame(robot)  # None: the world's

    def position(self, positions: np.ndarray) -> np.ndarray:
        """The tool's position (m, base frame) with the joints at `positions` (the readings)."""
        self.q[self.idx_q] = np.asarray(positions, dtype=float)[self.read]
        pin.forwardKinematics(self.model, self.data, self.q)
        tool = pin.updateFramePlacement(self.model, self.data, self.frame_id)
        if self.base is None:
            return tool.translation.copy()
        base = pin.updateFramePlacement(self.model, self.data, self.base)
        return base.actInv(tool).translation.copy()


class Pacer:
    """A value that moves toward what is wanted at most `max_speed` (m/s) along a straight line:
    a leader that jumps (a noisy reading, the first reading after a silence) moves the target at
    that speed, never at once. Starts at `start`."""

    def __init__(self, start: np.ndarray, max_speed: float):
        self.value = np.array(start, dtype=float)
        self.max_speed = float(max_speed)

    def step(self, want: np.ndarray, dt: float) -> np.ndarray:
        """One tick of `dt` s toward `want`: the new value (a copy)."""
        d = np.asarray(want, dtype=float) - self.value
        dist = float(np.linalg.norm(d))
        most = self.max_speed * dt
        if dist > most:
            d *= most / dist
        self.value = self.value + d
        return self.value.copy()


def is_position_track(track: Track) -> bool:
    """Whether a track's first three values are a frame's position (a position or pose track)."""
    kind = registry.kind_of(track)
    return kind is not None and kind.name in POSITION_KINDS


def follow_track(robot: Robot, choreography: Choreography, name: str, where: str
                 ) -> Choreography:
    """The choreography whose track `name` the leader's tool moves: its own, when it has a
    position or pose track of that name; else, when `name` is a frame of the robot, a copy with
    a position track of that name on that frame (relative, held where the frame starts; the
    config's track gains). UserError (one line, `where` first) otherwise."""
    for track in choreography.tracks:
        if track.name == name:
            if not is_position_track(track):
                kind = registry.kind_of(track)
                what = kind.name if kind else "unregistered"
                article = "an" if what[0] in "aeiou" else "a"
                raise UserError(f"{where}: track {name!r} of {choreography.name} is {article} "
                                f"{what} track (expected a position or pose track: a frame's "
                                "position)")
            return choreography
    frames = [f for f in frame_names(robot.model) if f != "universe"]
    if name not in frames:
        tracks = [t.name for t in choreography.tracks if is_position_track(t)]
        raise UserError(f"{where}: no track or frame {name!r} (expected a position track of "
                        f"{choreography.name} ({', '.join(tracks) or 'it has none'}) or a frame "
                        f"of {robot.name}: {', '.join(frames)})")
    gains = robot.config.control.gains.track
    kind = registry.get("position")
    assert kind is not None and kind.build is not None
    common = {"priority": "low", "weight": 1.0, "gains": Gains(gains.kp, gains.kd),
              "relative": True}
    track = kind.build(Section(name, Trajectory.constant(np.zeros(3)), robot.frame_id(name),
                               (), robot.model.nv, {}, common))
    return dataclasses.replace(choreography, tracks=[*choreography.tracks, track])
