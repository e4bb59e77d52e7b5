"""`robotd retarget`'s work, its arguments checked (`robotd.retarget.command`): read the clip,
plan, write the choreography, run the solver for the report, plot."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from robotd.choreography import load_choreography
from robotd.model.robot import Robot, load_robot
from robotd.recording.generate import generate
from robotd.retarget import report as rep
from robotd.retarget.bvh import read_bvh
from robotd.retarget.plan import Options, make_plan
from robotd.retarget.plot import plot
from robotd.retarget.robot_parts import find_parts
from robotd.retarget.segment import segment_end
from robotd.retarget.skeleton_map import load_map, resolve
from robotd.retarget.write import choreography_text, write_choreography
from robotd.solver import SolverParams


def _solved(args: argparse.Namespace, robot: Robot, out: Path):  # noqa: ANN202 - a Recording
    """The written choreography run through the solver (None with --no-solve)."""
    if args.no_solve:
        return None
    choreo = load_choreography(out, robot)
    params = SolverParams.from_robot(robot, None, consistency=not args.kinematic)
    return generate(robot, choreo, params)


def retarget(args: argparse.Namespace) -> int:
    """Retarget `args.clip` onto `args.config`'s robot into `args.output` and its report."""
    t0 = time.perf_counter()
    robot = load_robot(args.config)
    given = load_map(args.map)
    clip = read_bvh(args.clip)
    m = resolve(clip.names, given, Path(args.clip))
    end = segment_end(clip, args.start, args.end, args.speed)
    parts = find_parts(robot, m.robot)
    opts = Options(start=args.start, end=end, speed=args.speed, mirror=args.mirror,
                   kinematic=args.kinematic)
    plan = make_plan(clip, m, parts, opts)
    out = Path(args.output)
    text = choreography_text(plan, parts, out.stem, Path(args.clip).name, opts.key_rate,
                             args.kinematic)
    write_choreography(out, text)
    rec = _solved(args, robot, out)
    report = rep.build(plan, rec, kinematic=args.kinematic)
    report["seconds"] = round(time.perf_counter() - t0, 3)
    report["skeleton_map"] = m.source
    report_path = out.with_suffix(".report.json")
    rep.write(report_path, report)
    print(f"{out}: {Path(args.clip).name} [{args.start:g}, {end:g}] s on {robot.name}"
          f"{' (kinematic)' if args.kinematic else ''}{' (mirrored)' if args.mirror else ''}, "
          f"report {report_path}")
    for line in rep.lines(report):
        print(line)
    if args.plot:
        for path in plot(plan, report, args.plot):
            print(path)
    sys.stdout.flush()
    return 0
