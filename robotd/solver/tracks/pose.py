"""Full pose (position and orientation) of a frame: six rows, [linear; angular]."""

from __future__ import annotations

from types import ModuleType

import numpy as np

from robotd.solver.kinematics import Kinematics
from robotd.solver.tracks.frame import FrameTrack
from robotd.solver.tracks.kind import NativeMirror, Section, TrackKind
from robotd.solver.tracks.mirroring import orientation_target, vector_target
from robotd.solver.tracks.orientation import FrameOrientationTrack
from robotd.solver.tracks.position import FramePositionTrack
from robotd.solver.trajectory import Sample, Trajectory


class FramePoseTrack(FrameTrack):
    """Targets are 6-vectors [x, y, z, φx, φy, φz] (position; rotation vector, see orientation)."""

    dim = 6
    kind = "pose"

    def __init__(self, name: str, frame_id: int, trajectory: Trajectory | None = None, **kw):
        self.position = FramePositionTrack(name, frame_id)
        self.orientation = FrameOrientationTrack(name, frame_id)
        super().__init__(name, frame_id, trajectory, **kw)
        self._split()

    def _split(self) -> None:
        self.position.trajectory = self.trajectory.columns(0, 3)
        self.orientation.trajectory = self.trajectory.columns(3, 6)
        self.position.relative = self.orientation.relative = self.relative

    def set_trajectory(self, trajectory: Trajectory, relative: bool | None = None) -> None:
        super().set_trajectory(trajectory, relative)
        self._split()

    def bind(self, kin: Kinematics) -> None:
        self.position.bind(kin)
        self.orientation.bind(kin)
        self.version += 1

    def value_now(self, kin: Kinematics) -> np.ndarray:
        return np.concatenate([self.position.value_now(kin), self.orientation.value_now(kin)])

    def clip_groups(self) -> list[tuple[int, int, float]]:
        return [(0, 3, self.position.max_error), (3, 6, self.orientation.max_error)]

    def compute_value(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self.frame_id).homogeneous

    def target(self, t: float) -> Sample:
        p, o = self.position.target(t), self.orientation.target(t)
        return Sample((p.value, o.value), np.concatenate([p.velocity, o.velocity]),
                      np.concatenate([p.acceleration, o.acceleration]), p.moving or o.moving)

    def compute_error(self, kin: Kinematics, target: Sample) -> np.ndarray:
        pos, rot = target.value
        return np.concatenate([
            self.position.compute_error(kin, Sample(pos, target.velocity, target.acceleration)),
            self.orientation.compute_error(kin, Sample(rot, target.velocity,
                                                       target.acceleration))])


def _build(s: Section) -> FramePoseTrack:
    return FramePoseTrack(s.name, s.frame_id, s.trajectory, **s.common)


def _mirror(track: FramePoseTrack, native: ModuleType, nv: int):
    out = native.PoseTrack()
    out.frame_id = track.frame_id
    out.position = vector_target(native, track.position)
    out.orientation = orientation_target(native, track.orientation)
    return out


KINDS = (TrackKind("pose", FramePoseTrack, NativeMirror("PoseTrack", "pose.hpp", _mirror),
                   build=_build, dim=6, components=("m", "m", "m", "rad", "rad", "rad"),
                   units="[x, y, z, rx, ry, rz] (m, rad)", target="frame", rpy=(3, 6)),)
