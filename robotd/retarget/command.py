"""`robotd retarget CONFIG CLIP.bvh -o CHOREO.yaml`: a person's motion capture clip to a
choreography the robot can do, with a report (CHOREO.report.json) of what was given up."""

from __future__ import annotations

import argparse

from robotd.core.errors import UserError
from robotd.core.outputs import check_output_dir, check_output_file
from robotd.retarget.segment import check_segment
from robotd.studio.mocap import MocapOptions


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand on robotd's parser."""
    p = sub.add_parser("retarget", help="a motion capture clip (BVH) to a choreography the robot "
                                        "can do without falling, with a report")
    p.add_argument("config", help="robot YAML file")
    p.add_argument("clip", help="BVH motion capture file")
    p.add_argument("-o", "--output", required=True, help="output choreography YAML (the report "
                   "goes beside it: NAME.report.json)")
    p.add_argument("--map", help="skeleton map YAML (role: BVH joint; default: the CMU, Mixamo "
                                 "or LAFAN1 names)")
    p.add_argument("--start", type=float, default=0.0, help="start of the clip segment [s]")
    p.add_argument("--end", type=float, help="end of the clip segment [s] (default: the clip's)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="play the clip this many times as fast (0.5: half speed)")
    p.add_argument("--kinematic", action="store_true",
                   help="no planning: the person's CoM as it was, the solver's consistency off "
                        "in the report (the kinematic baseline)")
    p.add_argument("--mirror", action="store_true", help="left ↔ right")
    p.add_argument("--plot", metavar="DIR", help="PNG figures of the plan and the report")
    p.add_argument("--no-solve", action="store_true",
                   help="write the choreography without running the solver for the report")
    p.set_defaults(func=main)


def _check(args: argparse.Namespace) -> None:
    check_segment(args.start, args.end, args.speed)
    check_output_file("-o", args.output)
    if args.plot:
        check_output_dir("--plot", args.plot)


def main(args: argparse.Namespace) -> int:
    """`robotd retarget`: check the arguments, then retarget (`robotd.retarget.run`)."""
    _check(args)
    from robotd.retarget.run import retarget  # lazy: the solver (heavy), not for every subcommand

    return retarget(args)


# --- `robotd studio --mocap CLIP.bvh`: the clip drawn beside the robot, retargeted in the panel
_STUDIO_OPTIONS = ("map", "start", "end", "speed", "kinematic", "mirror")


def add_studio_arguments(p: argparse.ArgumentParser) -> None:
    """`robotd studio`'s motion capture arguments (the same as `robotd retarget`'s)."""
    p.add_argument("--mocap", metavar="CLIP.bvh",
                   help="a motion capture clip: the person, scaled to the robot, drawn beside it "
                        "on the clip's timeline, retargeted from the panel (options below: "
                        "robotd retarget's)")
    p.add_argument("--map", help="with --mocap: skeleton map YAML (default: the CMU, Mixamo or "
                                 "LAFAN1 names)")
    p.add_argument("--start", type=float, help="with --mocap: start of the clip segment [s] "
                                               "(default 0)")
    p.add_argument("--end", type=float, help="with --mocap: end of the clip segment [s] "
                                             "(default: the clip's)")
    p.add_argument("--speed", type=float, help="with --mocap: play the clip this many times as "
                                               "fast (default 1)")
    p.add_argument("--kinematic", action="store_true",
                   help="with --mocap: retarget without planning (the person's own CoM)")
    p.add_argument("--mirror", action="store_true", help="with --mocap: left ↔ right")


def studio_mocap(args: argparse.Namespace):  # noqa: ANN201 - Callable[[Robot], Mocap] | None
    """What `robotd studio` hands the studio for `--mocap`: a function of the robot that reads
    the clip (`robotd.retarget.clip_source`); None without --mocap. Options without --mocap, or
    with --attach, and options out of range are one UserError line."""
    if args.mocap is None:
        given = [name for name in _STUDIO_OPTIONS if getattr(args, name) not in (None, False)]
        if given:
            raise UserError(f"--{given[0]}: only with --mocap CLIP.bvh")
        return None
    if args.attach is not None:
        raise UserError("--mocap: not with --attach (a clip is retargeted in a standalone "
                        "studio: robotd studio CONFIG --mocap CLIP.bvh)")
    options = MocapOptions(start=0.0 if args.start is None else args.start, end=args.end,
                           speed=1.0 if args.speed is None else args.speed,
                           kinematic=args.kinematic, mirror=args.mirror)
    check_segment(options.start, options.end, options.speed)
    clip, map_path = args.mocap, args.map

    def open_mocap(robot):  # noqa: ANN001, ANN202 - a Robot; a ClipSource
        from robotd.retarget.clip_source import open_clip  # lazy: the planner, the solver

        return open_clip(robot, clip, map_path, options)

    return open_mocap
