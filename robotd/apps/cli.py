"""The `robotd` command line. User errors end in clear lines on stderr and exit status 2."""

from __future__ import annotations

import argparse
import inspect
import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pinocchio as pin

from robotd.apps import demo
from robotd.apps.figures import torque_share, track_figures
from robotd.apps.plot import plot_recording
from robotd.choreography.select import choreography_for
from robotd.config.load import bus_specs
from robotd.config.schema import RobotConfig
from robotd.core import bounds as limits
from robotd.core.bounds import LIMITS
from robotd.core.errors import UserError
from robotd.core.extras import need_mujoco
from robotd.core.geometry import convex_hull, polygon_area
from robotd.core.outputs import check_output_dir, check_output_file
from robotd.core.shipped import choreography_path
from robotd.core.validation import reference
from robotd.core.yamlio import file_problem
from robotd.install import cli as install_cli
from robotd.model.one_foot import one_foot
from robotd.model.reach import gravity_loads, reaches
from robotd.model.robot import Robot, load_robot, sole_corners
from robotd.model.servo_map import servo_map
from robotd.model.stance import bend_directions, mirror_warnings
from robotd.motion.audit import StrictAudit
from robotd.retarget import command as retarget_command
from robotd.ros2 import cli as ros2_cli

__all__ = ["build_parser", "check_output_dir", "check_output_file", "main"]


def robot_summary(robot: Robot) -> dict:
    """The figures `robotd check` prints, as one JSON-able object."""
    model, q = robot.model, robot.q0
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    com = pin.centerOfMass(model, data, q)
    contacts, corners = [], []
    for c in robot.contacts:
        world = sole_corners(data, c)
        if c.active:
            corners.append(world)
        contacts.append({"name": c.name, "frame": c.frame, "mu": c.mu, "active": c.active,
                         "polygon": c.polygon.round(6).tolist(),
                         "area": round(polygon_area(c.polygon), 8)})
    support = convex_hull(np.vstack(corners)) if corners else np.zeros((0, 2))
    buses = bus_specs(robot.config)
    found = bend_directions(robot)
    return {
        "name": robot.name,
        "config": str(robot.path),
        "nq": model.nq,
        "nv": model.nv,
        "fixed_base": robot.fixed_base,
        "mass": round(robot.mass, 6),
        "com": [round(float(x), 6) for x in com],
        "joints": [{"name": j.name, "id": j.id, "servo": j.servo.name if j.servo else None,
                    "model_number": j.servo.model_number if j.servo else None,
                    "direction": j.direction, "offset": j.offset, "scale": j.scale,
                    "range": [j.lower, j.upper], "unit": joint_unit(robot, j.name),
                    "max_velocity": round(j.max_velocity, 4), "mode": j.mode,
                    "goal_current": j.goal_current, "current_limit": j.current_limit,
                    "pair": None if j.pair is None else asdict(j.pair),
                    "initial": round(float(q[j.idx_q]), 6)} for j in robot.joints],
        "passive": [j.name for j in robot.passive],
        "mimic": [{"joint": m.name, "follows": m.follows, "multiplier": m.multiplier,
                   "offset": m.offset} for m in robot.mimic],
        "contacts": contacts,
        "support_polygon": support.round(6).tolist(),
        "support_area": round(polygon_area(support), 8) if len(support) >= 3 else 0.0,
        "bus": asdict(next(iter(buses.values()))),
        "buses": {name: asdict(b) | {"servos": sum(len(j.servos()) for j in robot.joints
                                                     if j.bus == name)}
                  for name, b in buses.items()},
        "rate_hz": robot.config.control.rate_hz,
        "bends": [{"joint": b.joint, "kind": b.kind, "plus": b.plus, "minus": b.minus,
                   "range": b.range_words} for b in found.bends],
        "warnings": mirror_warnings(found),
        "servo_gains": servo_gains(robot),
        "one_foot": [{"contact": f.contact, "margin": round(f.margin, 4), "holds": f.holds,
                      "mode": list(f.mode)} for f in one_foot(robot)],
        **(arm_summary(robot) if robot.fixed_base else {}),
    }


def arm_summary(robot: Robot) -> dict:
    """A fixed-base robot's figures (`robotd.model.reach`): its tools' reach and the gravity
    load on its joints against stall."""
    return {
        "tools": [r._asdict() for r in reaches(robot)],
        "gravity": [{**g._asdict(), "share": None if g.share is None else round(g.share, 4)}
                    for g in gravity_loads(robot)],
    }


def joint_unit(robot: Robot, name: str) -> str:
    """'m' for a prismatic joint (a slide), 'rad' otherwise."""
    kind = robot.model.joints[robot.model.getJointId(name)].shortname()
    return "m" if kind.startswith(("JointModelPX", "JointModelPY", "JointModelPZ",
                                   "JointModelPrismatic")) else "rad"


def servo_gains(robot: Robot) -> list[dict]:
    """One entry per servo model and gains in use: the gains (register values: the configured
    ones, the factory value for the rest), which of them are configured, the holding stiffness
    they give [N·m/rad] (ServoModel.stiffness) and the joints with them."""
    groups: dict[tuple, dict] = {}
    for j in robot.joints:
        if j.servo is None:
            continue
        gains = j.servo.default_gains | j.gains
        key = (j.servo.name, tuple(sorted(gains.items())))
        entry = groups.setdefault(key, {
            "servo": j.servo.name, "gains": gains, "configured": sorted(j.gains),
            "stiffness": round(j.servo.stiffness(j.gains), 4), "joints": []})
        entry["joints"].append(j.name)
    return list(groups.values())


def _print_robot(s: dict) -> None:
    """The robot, its model, mass, CoM, loop rate and buses."""
    print(f"robot    {s['name']}   ({s['config']})")
    print(f"model    nq {s['nq']}  nv {s['nv']}  "
          f"{'fixed base' if s['fixed_base'] else 'free-flyer base'}  "
          f"{len(s['joints']) + sum(bool(j['pair']) for j in s['joints'])} servos, "
          f"{len(s['passive'])} passive joints"
          + (f", {len(s['mimic'])} mimic" if s["mimic"] else ""))
    print(f"mass     {s['mass']:.3f} kg")
    cx, cy, cz = s["com"]
    print(f"CoM      [{cx:+.4f}, {cy:+.4f}, {cz:+.4f}] m at the initial pose")
    print(f"loop     {s['rate_hz']:g} Hz")
    several = len(s["buses"]) > 1 or "bus" not in s["buses"]
    for name, b in s["buses"].items():
        label, count = (f"{name}: ", f"  ({b['servos']} servos)") if several else ("", "")
        print(f"bus      {label}{b['port']}  {b['baudrate']} bit/s  protocol {b['protocol']}  "
              f"latency timer {b['latency_timer']} ms  return delay {b['return_delay']} µs"
              f"{count}")


def _print_joints(s: dict) -> None:
    """The joints table: servos, pairs, passive and mimic joints."""
    print("\n  id  joint                  servo          dir   offset    range"
          "                      v max   initial")
    for j in s["joints"]:
        lo, hi = j["range"]
        unit = j["unit"]
        fmt = "+8.4f" if unit == "m" else "+7.3f"
        print(f"  {j['id']:>2}  {j['name']:<22} {j['servo']:<14} {j['direction']:+d}  "
              f"{j['offset']:+7.3f}  [{lo:{fmt}}, {hi:{fmt}}] {unit:<3}"
              f"{' ' * (2 if unit == 'm' else 4)}{j['max_velocity']:6.2f}  "
              f"{j['initial']:{fmt}}"
              + (f"  current-based position, goal current {j['goal_current']:g} A"
                 if j["mode"] == "current_position" else ""))
        if j["pair"]:
            p = j["pair"]
            print(f"  {p['id']:>2}  {'':<22} {j['servo']:<14} {p['direction']:+d}  "
                  f"{p['offset']:+7.3f}  second servo of {j['name']}, with {j['id']}; "
                  f"disagreement beyond {p['tolerance']:g} {unit} is a fault")
    for name in s["passive"]:
        print(f"   -  {name:<22} passive")
    for m in s["mimic"]:
        print(f"   -  {m['joint']:<22} follows {m['follows']} (× {m['multiplier']:g}"
              + (f" {m['offset']:+g}" if m["offset"] else "") + ")")


def _print_gains_contacts(s: dict) -> None:
    """The servo gains and the contacts with their support polygon."""
    if s["servo_gains"]:
        print("\n  servo          gains (* configured, others factory)   stiffness     joints")
        for g in s["servo_gains"]:
            gains = " ".join(f"{k} {v}{'*' if k in g['configured'] else ''}"
                             for k, v in g["gains"].items())
            names = ", ".join(g["joints"][:3]) + (f" (+{len(g['joints']) - 3} more)"
                                                  if len(g["joints"]) > 3 else "")
            print(f"  {g['servo']:<14} {gains:<37} {g['stiffness']:6.2f} N·m/rad  {names}")
    if s["contacts"]:
        print("\n  contact        frame              mu    active  corners  sole area")
        for c in s["contacts"]:
            print(f"  {c['name']:<14} {c['frame']:<18} {c['mu']:<5g} {str(c['active']):<7} "
                  f"{len(c['polygon']):>7}  {c['area'] * 1e4:7.1f} cm²")
        print(f"\nsupport polygon of the active contacts: {len(s['support_polygon'])} corners, "
              f"{s['support_area'] * 1e4:.1f} cm²")
    for f in s["one_foot"]:
        print(f"on {f['contact']} alone: the servos hold the robot up with {f['margin']:+.2f} "
              "N·m/rad against gravity" if f["holds"] else
              f"on {f['contact']} alone: the servos are {-f['margin']:.2f} N·m/rad too soft to "
              f"hold the robot up ({', '.join(f['mode'])} give way under gravity whatever their "
              "goals)")


def _print_arm(s: dict) -> None:
    """A fixed-base robot's tools and gravity loads."""
    if s.get("tools"):
        print("\n  tool frame             reach    at the initial pose [m]      from [m]")
        for r in s["tools"]:
            x, y, z = r["initial"]
            bx, by, bz = r["base"]
            print(f"  {r['frame']:<22} {r['reach']:.3f} m  [{x:+.3f}, {y:+.3f}, {z:+.3f}]   "
                  f"[{bx:+.3f}, {by:+.3f}, {bz:+.3f}]")
    if s.get("gravity"):
        print("\n  joint                  gravity load: initial   worst in range   stall    "
              "share")
        for g in s["gravity"]:
            stall = f"{g['stall']:7.3f}" if g["stall"] is not None else "      -"
            share = f"{100 * g['share']:5.1f} %" if g["share"] is not None else "      -"
            print(f"  {g['joint']:<22} {g['initial']:10.4f} {g['unit']:<4}  {g['worst']:10.4f}   "
                  f"   {stall}  {share}")


def _print_bends(s: dict) -> None:
    """The bend directions at the initial pose."""
    if s["bends"]:
        print("\n  bend directions at the initial pose (+: where a joint's positive direction "
              "moves its limb)")
        print("  joint                  axis   +              range [rad; slides: mm]")
        for b in s["bends"]:
            print(f"  {b['joint']:<22} {b['kind']:<6} {b['plus']:<14} {b['range']}")


def _print_summary(s: dict) -> None:
    """`robotd check`'s text: `robot_summary` section by section."""
    for section in (_print_robot, _print_joints, _print_gains_contacts, _print_arm,
                    _print_bends):
        section(s)

def cmd_check(args: argparse.Namespace) -> int:
    robot = load_robot(args.config)
    summary = robot_summary(robot)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    for line in summary["warnings"]:
        print(f"{robot.path}: warning: {line}", file=sys.stderr)
    return 0


def cmd_config_reference(args: argparse.Namespace) -> int:
    print("| key | type | unit | default | meaning |\n|---|---|---|---|---|")
    for key, tp, unit, default, doc in reference(RobotConfig):
        print(f"| `{key}` | {tp} | {unit} | {default.replace('|', '/')} | {doc} |")
    return 0


def limits_table() -> str:
    """The limits table of docs/reference/limits.md (Markdown): every limit, its value and what
    it bounds (the comment beside it in robotd/core/bounds.py)."""
    meaning = dict(re.findall(r"^\s+(\w+): \w+ = [^#\n]+#\s*(.+)$",
                              inspect.getsource(limits.Limits), re.M))
    rows = ["| limit | value | bounds |", "|---|---|---|"]
    for name, value in limits.reference():
        shown = f"{int(value):_}" if value.isdigit() else value
        rows.append(f"| `{name}` | {shown} | {meaning.get(name, '').replace('|', '/')} |")
    return "\n".join(rows)


def cmd_limits(args: argparse.Namespace) -> int:
    print(limits_table())
    return 0


def cmd_studio(args: argparse.Namespace) -> int:
    from robotd.studio import run as studio  # lazy: the studio plans with the solver (heavy)

    if args.choreography is not None:  # a shipped choreography by name, as everywhere
        args.choreography = str(choreography_path(args.choreography))
    # --mocap: robotd.retarget reads the clip and retargets it; the studio draws what it gets
    return studio.main(studio.studio_args(args), mocap=retarget_command.studio_mocap(args))


def cmd_ros2(args: argparse.Namespace) -> int:
    return ros2_cli.main(args)


def cmd_generate(args: argparse.Namespace) -> int:
    check_output_file("-o", args.output, ".npz")
    _check_rate_duration(args)
    robot = load_robot(args.config)
    choreo = choreography_for(robot, args.choreography)
    from robotd.recording.generate import (  # lazy: the solver (heavy), not for every subcommand
        generate,
    )
    from robotd.solver import SolverParams  # lazy: the solver (heavy), not for every subcommand

    params = SolverParams.from_robot(robot, args.rate, consistency=not args.no_consistency)
    audit = StrictAudit()
    rec = generate(robot, choreo, params, args.duration, audit)
    rec.save(args.output)
    print(f"{args.output}: {len(rec['t'])} ticks at {1 / params.dt:g} Hz, "
          f"{choreo.name} on {robot.name}"
          f"{' (no consistency)' if args.no_consistency else ''}")
    # The margin over the ticks integrated (a held tick's diagnostics are those of the motion
    # it refused).
    margin = audit.min_zmp_margin if audit.ticks > audit.held else None
    for line in generate_lines(rec.arrays, robot.fixed_base, margin):
        print(line)
    for line in audit.lines():
        print(line)
    return 0


def generate_lines(rec, fixed_base: bool, margin: float | None = None) -> list[str]:
    """The figures `robotd generate` prints under its first line: for a floating robot the
    ticks valid and corrected and the ZMP's least margin (`margin`, over the integrated ticks,
    when given and finite; else the recording's); for a fixed-base one the planned peak
    torque against the servos' stall torque; then each Cartesian track's largest and final
    distance from its reference and each track's final error (the choreography's own tracks:
    not the balance and posture tracks robotd adds)."""
    lines = []
    if not fixed_base:
        valid, corrected = rec["valid"], rec["corrected"]
        margins = np.asarray(rec["zmp_margin"], dtype=float)
        if margin is None or not math.isfinite(margin):
            margin = float(np.min(margins[np.isfinite(margins)])) \
                if np.isfinite(margins).any() else None
        shown = "none (no support polygon)" if margin is None else f"{1e3 * margin:.1f} mm"
        lines.append(f"  valid {int(valid.sum())}/{len(valid)} ticks, corrected "
                     f"{int(corrected.sum())}, min ZMP margin {shown}")
    share = torque_share(rec)
    if share is not None:
        lines.append(f"  peak planned torque {100 * share.share:.0f} % of stall "
                     f"({share.joint}: {share.torque:.3f} of {share.limit:.3f} N·m)")
    for f in track_figures(rec):
        if f.path_max is not None:
            lines.append(f"  path error  {f.name:<14} {1e3 * f.path_max:8.2f} mm max, "
                         f"{1e3 * f.path_final:.2f} mm final")
        lines.append(f"  final error {f.name:<14} {1e3 * f.final:8.2f} {f.unit}")
    return lines


def cmd_plot(args: argparse.Namespace) -> int:
    problem = file_problem(Path(args.recording), sys.maxsize, "")
    if problem is not None:
        raise UserError(problem.line(Path(args.recording)))
    check_output_dir("-o", args.output)
    for path in plot_recording(args.recording, args.output):
        print(path)
    return 0


def cmd_mockbus(args: argparse.Namespace) -> int:
    from robotd.bus.mock.serve import serve  # lazy: the bus stack, not for every subcommand

    return serve(servo_map(load_robot(args.config)), args)


def cmd_scan(args: argparse.Namespace) -> int:
    from robotd.bus.scan import scan_targets  # lazy: the bus stack, not for every subcommand

    protocols = [float(args.protocol)] if args.protocol else None
    robot = load_robot(args.config) if args.config else None
    targets = scan_targets(servo_map(robot) if robot is not None else None, args.port, args.bus)
    listing, failed = [], False
    for target in targets:
        found = target.run(args.baud or None, protocols)
        where = f"{target.port}" + (f" (bus {target.bus})" if target.named else "")
        listing += [{"id": f.id, "model": f.model, "model_number": f.model_number,
                     "firmware": f.firmware, "baudrate": f.baudrate, "protocol": f.protocol,
                     **({"bus": target.bus} if target.named else {})} for f in found]
        if not args.json:
            print(f"{len(found)} servo(s) on {where}")
            for f in found:
                print(f"  id {f.id:>3}  {f.model:<14} model {f.model_number:<5} firmware "
                      f"{f.firmware if f.firmware is not None else '?':<4} {f.baudrate:>8} "
                      f"bit/s  protocol {f.protocol}")
        if robot is not None:
            problems = target.compare(found)
            for line in problems:
                print(line, file=sys.stderr if args.json else sys.stdout)
            failed |= bool(problems)
            if not problems and not args.json:
                print(f"matches {args.config}" + (f" (bus {target.bus})" if target.named else ""))
    if args.json:
        print(json.dumps(listing))
    return 1 if failed else 0


def cmd_simulate(args: argparse.Namespace) -> int:
    need_mujoco()
    from robotd.apps.simulate import simulate, summary  # lazy: mujoco, the sim extra

    check_output_file("-o", args.output, ".npz")
    _check_rate_duration(args)
    if args.mjcf is not None:
        problem = file_problem(Path(args.mjcf), LIMITS.mjcf_bytes, "mjcf_bytes")
        if problem is not None:
            raise UserError(f"--mjcf: {problem.line(Path(args.mjcf))}")
    robot = load_robot(args.config)
    choreo = choreography_for(robot, args.choreography)
    rec = simulate(robot, choreo, consistency=not args.no_consistency, rate_hz=args.rate,
                   duration=args.duration, mjcf=args.mjcf,
                   **({} if args.hold is None else {"hold": args.hold}))
    rec.save(args.output)
    s = summary(rec)
    if args.json:
        print(json.dumps(s))
        return 0
    print(f"{args.output}: {s['ticks']} ticks of {choreo.name} on the simulated {robot.name} "
          f"({rec['sim_model']}){' (no consistency)' if args.no_consistency else ''}")
    for line in simulate_lines(s):
        print(line)
    return 0


def simulate_lines(s: dict) -> list[str]:
    """The figures `robotd simulate` prints under its first line (`simulate.summary`): a
    floating robot's balance (uprightness, slip, the simulated ZMP), a fixed-base one's tool
    paths and joint torques against stall; then the tracks' final errors in physics."""
    lines = []
    if s["fixed_base"]:
        for name, mm in s["path_max_mm"].items():
            lines.append(f"  path error  {name:<14} {mm:8.2f} mm max in physics "
                         f"({s['planned_path_max_mm'].get(name, float('nan')):.2f} planned)")
        peak = s["torque_peak"]
        if peak is not None:
            lines.append(f"  peak torque {100 * peak['share']:.0f} % of stall in physics "
                         f"({peak['joint']}: {peak['torque']:.3f} of {peak['stall']:.3f} N·m)")
    else:
        fell = f"FELL at {s['fell_t']:.2f} s" if s["fell"] else "stayed up"
        lines.append(f"  {fell}: uprightness min {s['upright_min']:.3f} at "
                     f"{s['upright_min_t']:.2f} s (judged over the run and a {s['hold_s']:g} s "
                     f"hold), feet slip max {s['slip_max_mm']:.1f} mm")
        if s["tipping_end"]:
            capture = s["capture_margin_end_mm"]
            lines.append(f"  still tipping at the end: leaning further at "
                         f"{s['tilt_rate_end']:.2f} rad/s, capture point "
                         + (f"{abs(capture):.0f} mm {'inside' if capture >= 0 else 'outside'}"
                            " the soles" if capture is not None else "undefined"))
        lines.append(f"  simulated ZMP inside the soles {100 * s['sim_zmp_inside']:.1f} % of "
                     f"ticks (planned {100 * s['planned_zmp_inside']:.1f} %), corrected "
                     f"{s['corrected']}")
    for name, err in s["final_error_mm"].items():
        planned = s["planned_final_error_mm"].get(name)
        lines.append(f"  final error {name:<14} {err:8.1f} mm/mrad in physics"
                     + (f" ({planned:.1f} planned)" if planned is not None else ""))
    return lines


def _check_rate_duration(args: argparse.Namespace) -> None:
    if args.rate is not None and not 1 <= args.rate <= 2000:
        raise UserError(f"--rate: out of range (got {args.rate:g}, expected 1 to 2000 Hz)")
    if args.duration is not None and not 0 < args.duration <= 86400:
        raise UserError(f"--duration: out of range (got {args.duration:g}, expected 0 < s ≤ 86400)")
    hold = getattr(args, "hold", None)
    if hold is not None and not 0 <= hold <= LIMITS.sim_hold_seconds:
        raise UserError(f"--hold: out of range (got {hold:g}, expected 0 ≤ s ≤ "
                        f"{LIMITS.sim_hold_seconds:g}: limits.sim_hold_seconds)")


def cmd_run(args: argparse.Namespace) -> int:
    from robotd.apps.run import run  # lazy: the daemon and its solver (heavy)

    _check_rate_duration(args)
    if getattr(args, "record", None):
        check_output_file("--record", args.record)
    for flag in ("leader_port", "leader_track"):
        if getattr(args, flag, None) and not getattr(args, "leader", None):
            raise UserError(f"--{flag.replace('_', '-')}: only with --leader (the leader arm's "
                            "config)")
    return run(args)


def _add_check(sub: argparse._SubParsersAction) -> None:
    """`robotd check`'s arguments."""
    p = sub.add_parser("check", help="validate a robot config and print its summary")
    p.add_argument("config", help="robot YAML file")
    p.add_argument("--json", action="store_true", help="one JSON object instead of text")
    p.set_defaults(func=cmd_check)


def _add_run(sub: argparse._SubParsersAction) -> None:
    """`robotd run`'s arguments."""
    p = sub.add_parser("run", help="run the daemon: stream the choreography to the servos")
    p.add_argument("--config", required=True, help="robot YAML file")
    p.add_argument("--port", action="append", metavar="[NAME=]PATH",
                   help="serial device of bus NAME (repeatable), or PATH for a one-bus config "
                        "(default: the config's ports)")
    p.add_argument("--socket", help="control socket (default: the config's control.socket)")
    p.add_argument("--choreography", help="choreography YAML (default: the config's)")
    p.add_argument("--duration", type=float, help="stop after this many seconds of motion")
    p.add_argument("--rate", type=float, help="loop rate in Hz (default: control.rate_hz)")
    p.add_argument("--sim", action="store_true",
                   help="drive the MuJoCo simulation of the robot in real time instead of servos")
    p.add_argument("--choreography-dir",
                   help="directory the socket's `load` reads from (default: the config's "
                        "control.files.choreographies)")
    p.add_argument("--recording-dir",
                   help="directory `record start` writes into, made by the first recording "
                        "(default: the config's control.files.recordings)")
    p.add_argument("--record", metavar="FILE",
                   help="record from the start of the motion until the daemon stops: FILE.npz, "
                        "or FILE.mcap (rosbag2 MCAP), in the recordings directory")
    p.add_argument("--leader", metavar="LEADER_CONFIG",
                   help="teleoperation: a leader arm (its config), torque off and moved by "
                        "hand, read at the loop rate on its own bus; each follower joint follows "
                        "the leader joint of the same name, or, when none has a leader joint's "
                        "name, the leader's tool moves a track of the follower (the follower "
                        "config's leader: section)")
    p.add_argument("--leader-port", metavar="PATH",
                   help="the leader's serial port (default: its config's)")
    p.add_argument("--leader-track", metavar="TRACK",
                   help="the follower's track (or frame) the leader's tool moves, e.g. "
                        "right_hand or r_hand (default: the follower config's leader.track)")
    p.set_defaults(func=cmd_run)


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    """`robotd simulate`'s arguments."""
    p = sub.add_parser("simulate", help="run a choreography through the daemon loop against the "
                                        "physics simulation, faster than real time, into an NPZ")
    p.add_argument("config", help="robot YAML file")
    p.add_argument("choreography", nargs="?", help="choreography YAML (default: the config's)")
    p.add_argument("-o", "--output", required=True, help="output .npz")
    p.add_argument("--no-consistency", action="store_true",
                   help="skip the consistency check and correction (kinematic-only baseline)")
    p.add_argument("--mjcf", help="simulate this MJCF model (joints matched by name) instead of "
                                  "the config's sim.mjcf or the model built from the config")
    p.add_argument("--rate", type=float, help="loop rate in Hz (default: control.rate_hz)")
    p.add_argument("--duration", type=float,
                   help="seconds of motion (default: the choreography's)")
    p.add_argument("--hold", type=float,
                   help="seconds simulated after the motion, its last targets held, so that a "
                        "robot still tipping falls within the run (default 2)")
    p.add_argument("--json", action="store_true", help="one JSON object of the figures")
    p.set_defaults(func=cmd_simulate)


def _add_generate(sub: argparse._SubParsersAction) -> None:
    """`robotd generate`'s arguments."""
    p = sub.add_parser("generate", help="run a choreography offline into an NPZ file")
    p.add_argument("config", help="robot YAML file")
    p.add_argument("choreography", nargs="?", help="choreography YAML (default: the config's)")
    p.add_argument("-o", "--output", required=True, help="output .npz")
    p.add_argument("--rate", type=float, help="tick rate in Hz (default: control.rate_hz)")
    p.add_argument("--duration", type=float, help="seconds (default: the choreography's)")
    p.add_argument("--no-consistency", action="store_true",
                   help="skip the consistency check and correction (kinematic-only baseline)")
    p.set_defaults(func=cmd_generate)


def _add_plot(sub: argparse._SubParsersAction) -> None:
    """`robotd plot`'s arguments."""
    p = sub.add_parser("plot", help="PNG figures of a recording")
    p.add_argument("recording", help=".npz from generate, simulate or record")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.set_defaults(func=cmd_plot)


def _add_mockbus(sub: argparse._SubParsersAction) -> None:
    """`robotd mockbus`'s arguments."""
    p = sub.add_parser("mockbus", help="serve a robot's virtual servos on pseudo-terminals, "
                                       "one per bus",
                       description="Serves every bus of the config on a pty of its own and "
                                   "prints where: the path for a one-bus config, else a line "
                                   "'bus NAME: PATH' per bus. A fault flag's ID may be written "
                                   "BUS/ID (needed when the id is on several buses).")
    p.add_argument("--config", required=True, help="robot YAML file (servo ids and models)")
    p.add_argument("--trace", help="JSONL of every instruction received and register change")
    p.add_argument("--link", help="also keep a symlink at this path to the current pty (with "
                                  "several buses: PATH.NAME for each)")
    p.add_argument("--silent", action="append", default=[], metavar="ID:[+]START[:DUR]",
                   help="servo ID stops answering at START s for DUR s (default: for good); "
                        "+START counts from the first torque-on")
    p.add_argument("--overload", action="append", default=[], metavar="ID:[+]T",
                   help="overload shutdown of servo ID at T s (+T: from the first torque-on)")
    p.add_argument("--vanish", action="append", default=[], metavar="[BUS/][+]START:DUR",
                   help="the bus disappears (pty closed) at START s for DUR s (+START: "
                        "from the first torque-on); every bus unless BUS/ is given")
    p.add_argument("--late-ping", action="append", default=[], metavar="ID:DELAY_MS[:COUNT]",
                   help="servo ID's first COUNT ping replies (default 1, 0: every one) come "
                        "DELAY_MS late, after the host gave up on them (start-up robustness)")
    p.add_argument("--short-reads", type=float, default=0.0, metavar="P",
                   help="each reply loses a random tail with probability P until the first "
                        "torque-on (start-up robustness)")
    p.add_argument("--hand", action="append", default=[], metavar="ID:TICKS[:[+|@]START]",
                   help="teach by hand: once servo ID's torque was on (or from START s on, "
                        "+START: after its first Torque Enable write, on or off: a leader arm "
                        "that is never torqued; @START: after the host's first group read of "
                        "it: a leader, once its follower's loop reads it), whenever it is off a "
                        "person moves it to TICKS (at 1 rad/s)")
    p.add_argument("--grip", action="append", default=[], metavar="ID:TICKS",
                   help="an object at TICKS that servo ID's shaft cannot pass (a gripper closing "
                        "on it): blocked there, its current rises to its Goal Current "
                        "(current-based position mode) or its stall current (position mode: an "
                        "overload shutdown after 3 s)")
    p.add_argument("--corrupt", type=float, default=0.0, help="fraction of reply bytes flipped")
    p.add_argument("--delay", type=float, default=0.0, help="extra reply delay [s]")
    p.add_argument("--seed", type=int, default=0, help="seed of the corruption and short reads")
    p.set_defaults(func=cmd_mockbus)


def _add_scan(sub: argparse._SubParsersAction) -> None:
    """`robotd scan`'s arguments."""
    p = sub.add_parser("scan", help="find every servo on a port, or on each bus of a config "
                                    "(all baud rates, protocols)")
    p.add_argument("--port", action="append", metavar="[NAME=]PATH",
                   help="serial device to scan (with --config: in place of bus NAME's port; "
                        "default: every bus's port from the config)")
    p.add_argument("--bus", help="only this bus of the config")
    p.add_argument("--baud", type=int, action="append", help="baud rate(s) to try")
    p.add_argument("--protocol", choices=["1", "2"], help="only this protocol")
    p.add_argument("--config", help="compare with this robot config (each bus with its servos)")
    p.add_argument("--json", action="store_true", help="one JSON list of the servos found")
    p.set_defaults(func=cmd_scan)


def _add_studio(sub: argparse._SubParsersAction) -> None:
    """`robotd studio`'s arguments."""
    p = sub.add_parser("studio", help="the figure in 3-D in a browser: drag targets, live "
                                      "through the solver; timeline; keyframes")
    p.add_argument("config", nargs="?", help="robot YAML file (with --attach: default the "
                                             "daemon's)")
    p.add_argument("choreography", nargs="?", help="choreography YAML (default: the config's; "
                   "with --attach: the keyframes authored, default a track per non-contact "
                   "frame)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to serve on (default 127.0.0.1: reach it through an SSH "
                        "tunnel; another address carries the token in plain HTTP)")
    p.add_argument("--port", type=int, default=8080, help="port to serve on (default 8080)")
    p.add_argument("--attach", metavar="SOCKET",
                   help="draw a running daemon (its control socket); read-only unless --control")
    p.add_argument("--control", action="store_true",
                   help="with --attach: drags become the daemon's live targets, "
                        "and teach (torque off) is offered, confirmed in the page")
    p.add_argument("--token-file", metavar="PATH",
                   help="a fixed token from PATH (a file only you can read, mode 0600); "
                        "default: $ROBOTD_STUDIO_TOKEN, else a new random token per start")
    p.add_argument("--recording", action="append", metavar="NPZ",
                   help="a recording for the timeline (repeat: shown side by side)")
    p.add_argument("--no-balance", action="store_true",
                   help="plan without robotd's default balance tracks (the choreography's only)")
    p.add_argument("--no-ghost", action="store_true",
                   help="no kinematic-only ghost (halves the studio's solver work)")
    p.add_argument("--save", metavar="YAML", help="where the panel saves the keyframes")
    p.add_argument("--rate", type=float, help="solver rate in Hz (default: control.rate_hz)")
    retarget_command.add_studio_arguments(p)  # --mocap CLIP.bvh and its options
    p.set_defaults(func=cmd_studio)


def _add_demo(sub: argparse._SubParsersAction) -> None:
    """`robotd demo`'s arguments."""
    p = sub.add_parser("demo", help="the demo: the daemon on a mock bus, live target, recording, "
                                    "plots (and the studio)")
    demo.add_arguments(p)
    p.set_defaults(func=lambda a: demo.main(a.output, studio=not a.no_studio, port=a.port))


def _add_ros2(sub: argparse._SubParsersAction) -> None:
    """`robotd ros2`'s arguments."""
    p = sub.add_parser("ros2", help="a ROS 2 node for a running daemon (joint_states, tf, "
                                    "robot_description, diagnostics, targets, services)")
    ros2_cli.add_arguments(p)
    p.set_defaults(func=cmd_ros2)


def _add_config_reference(sub: argparse._SubParsersAction) -> None:
    """`robotd config-reference`'s arguments."""
    p = sub.add_parser("config-reference", help="print the config reference (Markdown)")
    p.set_defaults(func=cmd_config_reference)


def _add_limits(sub: argparse._SubParsersAction) -> None:
    """`robotd limits`'s arguments."""
    p = sub.add_parser("limits", help="print every size and time limit (Markdown)")
    p.set_defaults(func=cmd_limits)


SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_check, _add_run, _add_simulate, _add_generate, _add_plot, _add_mockbus, _add_scan,
    _add_studio, _add_demo, install_cli.add_parsers, retarget_command.add_parser, _add_ros2,
    _add_config_reference, _add_limits)


def build_parser() -> argparse.ArgumentParser:
    """The `robotd` parser: every subcommand of SUBCOMMANDS, in this order."""
    parser = argparse.ArgumentParser(prog="robotd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except UserError as exc:
        for line in exc.lines:
            print(line, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `robotd check … | head`
        sys.stderr.close()
        return 0
