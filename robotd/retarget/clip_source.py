"""A clip for `robotd studio --mocap CLIP.bvh`: `robotd retarget`'s own reading, map, scaling and
planning behind the studio's `Mocap` interface (`robotd.studio.mocap`), so the studio draws the
very person the retargeter plans from and loads the very choreography it writes."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from robotd.choreography import load_choreography
from robotd.model.robot import Robot
from robotd.recording.generate import generate
from robotd.retarget import report as rep
from robotd.retarget.bvh import read_bvh
from robotd.retarget.person import ground_points
from robotd.retarget.plan import Options, make_plan
from robotd.retarget.robot_parts import find_parts
from robotd.retarget.segment import check_segment, segment_end
from robotd.retarget.skeleton_map import load_map, resolve
from robotd.retarget.write import choreography_text
from robotd.solver import SolverParams
from robotd.studio.mocap import ClipInfo, MocapOptions, Retargeted, Skeleton


class ClipSource:
    """The clip at `path` for `robot` (its joints named by the map at `map_path`, None: the
    default maps), with the command line's `options`. Reading it checks everything `robotd
    retarget` checks: a bad file, map or segment is one UserError line."""

    def __init__(self, robot: Robot, path: str | Path, map_path: str | Path | None,
                 options: MocapOptions):
        self.robot = robot
        self.path = Path(path)
        given = load_map(map_path)
        self.clip = read_bvh(self.path)
        self.map = resolve(self.clip.names, given, self.path)
        self.parts = find_parts(robot, self.map.robot)
        check_segment(options.start, options.end, options.speed)
        segment_end(self.clip, options.start, options.end, options.speed)
        self.options = options
        _, _, scale, _ = ground_points(self.clip, self.map, self.parts.leg)
        self.info = ClipInfo(self.path.name, self.clip.duration, self.clip.frames,
                             self.clip.frame_time, self.map.source, scale)
        self.bones = np.array([(p, j) for j, p in enumerate(self.clip.parents) if p >= 0],
                              dtype=int).reshape(-1, 2)

    def _first(self, start: float) -> int:
        return int(round(start / self.clip.frame_time))

    def skeleton(self, options: MocapOptions) -> Skeleton:
        """Every frame of the clip scaled and placed as the retargeter places the segment from
        `options.start` (its first frame faces +x, the feet's midpoint at the origin)."""
        check_segment(options.start, options.end, options.speed)
        segment_end(self.clip, options.start, options.end, options.speed)
        points, _, _, _ = ground_points(self.clip, self.map, self.parts.leg,
                                        first=self._first(options.start), mirror=options.mirror)
        t = np.arange(self.clip.frames) * self.clip.frame_time
        return Skeleton(t, points, self.bones, tuple(self.clip.names))

    def retarget(self, options: MocapOptions, progress: Callable[[str], None]) -> Retargeted:
        """The segment retargeted as `robotd retarget` does (`progress` hears each stage), the
        solver run over the result for the report unless `options.solve` is off."""
        check_segment(options.start, options.end, options.speed)
        end = segment_end(self.clip, options.start, options.end, options.speed)
        progress(f"planning {self.info.name} [{options.start:g}, {end:g}] s …")
        opts = Options(start=options.start, end=end, speed=options.speed,
                       mirror=options.mirror, kinematic=options.kinematic)
        plan = make_plan(self.clip, self.map, self.parts, opts)
        name = f"{self.path.stem}_retargeted"
        text = choreography_text(plan, self.parts, name, self.path.name, opts.key_rate,
                                 options.kinematic)
        rec = None
        if options.solve:
            progress(f"running the solver over {float(plan.t[-1]):.1f} s for the report …")
            rec = self._solved(text, options.kinematic)
        report = rep.build(plan, rec, kinematic=options.kinematic)
        assert plan.clip_t is not None
        return Retargeted(name, text, tuple(line.strip() for line in rep.lines(report)),
                          plan.t.copy(), plan.clip_t.copy())

    def _solved(self, text: str, kinematic: bool):  # noqa: ANN202 - a Recording
        """The choreography `text` run through the solver (as `robotd retarget` does)."""
        fd, tmp = tempfile.mkstemp(prefix=".retarget.", suffix=".yaml")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            choreo = load_choreography(tmp, self.robot)
        finally:
            Path(tmp).unlink(missing_ok=True)
        params = SolverParams.from_robot(self.robot, None, consistency=not kinematic)
        return generate(self.robot, choreo, params)


def open_clip(robot: Robot, path: str | Path, map_path: str | Path | None,
              options: MocapOptions) -> ClipSource:
    """`ClipSource` (what the `studio` command hands the studio)."""
    return ClipSource(robot, path, map_path, options)
