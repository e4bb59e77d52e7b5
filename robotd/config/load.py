"""Load a robot config: structure, then every cross-check that needs no Pinocchio model."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robotd.config.network import check_network
from robotd.config.schema import BusSpec, ContactSpec, JointSpec, RobotConfig
from robotd.core.bounds import LIMITS
from robotd.core.names import did_you_mean, expected_name
from robotd.core.shipped import config_path
from robotd.core.validation import INVALID, parse
from robotd.core.yamlio import KeyPath, Kind, Source, file_problem, load_yaml
from robotd.servos.model import ServoModel, find_servo_model, servo_models

# Baud rates a Dynamixel bus can run at, by protocol (from the servos' Baud Rate codes).
_P2_BAUDS = {9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000}
_P1_BAUDS = {9600, 19200, 57600, 115200, 200_000, 250_000, 400_000, 500_000, 1_000_000,
             2_250_000, 2_500_000, 3_000_000}


@dataclass
class LoadedConfig:
    config: RobotConfig
    src: Source
    servos: dict[str, ServoModel]  # joint name → servo model (joints with a known model only)
    polygons: dict[str, np.ndarray]  # contact name → K×2 sole corners, counter-clockwise

    @property
    def base_dir(self) -> Path:
        return self.src.path.parent

    def resolve(self, relative: str) -> Path:
        return (self.base_dir / relative).resolve()


def load_config(path: str | Path) -> LoadedConfig:
    """Parse and check a config. Problems are recorded on `.src` (not raised): the model checks
    add theirs, and `load_robot` raises them all at once. A bare name that is no file here
    (`op3`) is the shipped config of that name."""
    src = load_yaml(config_path(path))
    cfg = parse(RobotConfig, src.data, (), src)
    if cfg is INVALID:
        src.raise_if_problems()
    loaded = LoadedConfig(cfg, src, {}, {})
    _check_model_source(loaded)
    _check_joints(loaded)
    _check_speeds(loaded)
    _check_gains(loaded)
    _check_bus(loaded)
    _check_network(loaded)
    _check_leader(loaded)
    for name, contact in cfg.contacts.items():
        poly = _contact_polygon(contact, ("contacts", name), src)
        if poly is not None:
            loaded.polygons[name] = poly
    if cfg.choreography is not None:
        _check_file(loaded, ("choreography",), cfg.choreography, "a choreography file",
                    LIMITS.yaml_bytes, "yaml_bytes")
    return loaded


def _check_file(loaded: LoadedConfig, path: KeyPath, relative: str, what: str, limit: int,
                limit_name: str) -> bool:
    """A file the config names: a regular file within its size limit (stat only: a FIFO or a
    device is never opened). Records the problem and returns False otherwise."""
    resolved = loaded.resolve(relative)
    problem = file_problem(resolved, limit, limit_name)
    if problem is None:
        return True
    loaded.src.problem(path, problem.message, Kind(text=problem.got) if problem.got else relative,
                       problem.expected or f"{what} relative to {loaded.base_dir}")
    return False


def _check_model_source(loaded: LoadedConfig) -> None:
    model, src = loaded.config.model, loaded.src
    if model is None:
        return
    if (model.urdf is None) == (model.links is None) and not src.has_problem(("model",)):
        src.problem(("model",), "give exactly one of `urdf` and `links`",
                    expected="model: {urdf: FILE} or model: {links: [...]}")
    if model.urdf is not None:
        _check_file(loaded, ("model", "urdf"), model.urdf, "a URDF file", LIMITS.urdf_bytes,
                    "urdf_bytes")
    for name in loaded.config.sim.joints:
        if name not in loaded.config.joints:
            src.problem(("sim", "joints", name), "not a configured joint", name,
                        expected_name("a joint under `joints`", name, loaded.config.joints))
    mjcf = loaded.config.sim.mjcf
    if mjcf is not None:
        _check_file(loaded, ("sim", "mjcf"), mjcf, "an MJCF file", LIMITS.mjcf_bytes,
                    "mjcf_bytes")


def _check_joints(loaded: LoadedConfig) -> None:
    cfg, src = loaded.config, loaded.src
    ids: dict[tuple[str, int], str] = {}  # (bus, id) → joint: ids are unique per bus
    for name, j in cfg.joints.items():
        path = ("joints", name)
        if j.id is not None:
            key = (joint_bus(cfg, j), j.id)
            if key in ids:
                src.problem(path + ("id",), f"servo id already used by joint {ids[key]!r}", j.id,
                            "ids unique on the bus" if not cfg.buses else
                            f"ids unique on bus {key[0]}")
            else:
                ids[key] = name
        servo = find_servo_model(j.servo) if j.servo is not None else None
        if j.servo is not None and servo is None:
            src.problem(path + ("servo",), "unknown servo model", j.servo,
                        "one of " + ", ".join(servo_models()) + did_you_mean(j.servo,
                                                                             servo_models()))
        if servo is not None:
            loaded.servos[name] = servo
            _check_mode(src, path, j, servo)
        if j.range is None:
            continue
        lo, hi = j.range
        if not lo < hi:
            src.problem(path + ("range",), "range not ordered", list(j.range),
                        "[min, max], min < max")
            continue
        if servo is not None:
            a, b = servo.reachable(1, 0.0)
            a, b = sorted(j.offset + j.direction * j.scale * x for x in (a, b))
            if lo < a - 1e-9 or hi > b + 1e-9:
                how = (f"offset {j.offset:g} and direction {j.direction:+d}" if j.scale == 1
                       else f"offset {j.offset:g}, direction {j.direction:+d} and scale "
                            f"{j.scale:g}")
                src.problem(path + ("range",), f"outside what the {servo.name} can reach with "
                            + how, list(j.range), f"within [{a:.4f}, {b:.4f}]"
                            + (" rad" if j.scale == 1 else ""))
            if j.pair is not None:
                a, b = servo.reachable(1, 0.0)
                a, b = sorted(j.pair.offset + j.pair.direction * j.scale * x for x in (a, b))
                if lo < a - 1e-9 or hi > b + 1e-9:
                    src.problem(path + ("range",), f"outside what its second servo (id "
                                f"{j.pair.id}, a {servo.name}) can reach with offset "
                                f"{j.pair.offset:g} and direction {j.pair.direction:+d}",
                                list(j.range), f"within [{a:.4f}, {b:.4f}]")
    for name, j in cfg.joints.items():  # a second servo's id: after every joint's own
        if j.pair is not None:
            key = (joint_bus(cfg, j), j.pair.id)
            if key in ids:
                src.problem(("joints", name, "pair", "id"), "servo id already used by joint "
                            f"{ids[key]!r}", j.pair.id, "the second servo's own id, unique on "
                            "the bus" if not cfg.buses else f"an id unique on bus {key[0]}")
            else:
                ids[key] = name
    for i, name in enumerate(cfg.passive):
        if name in cfg.joints:
            src.problem(("passive", i), "joint both passive and driven by a servo", name,
                        "each joint either in `joints` or in `passive`")


def _check_mode(src, path: tuple, j, servo) -> None:
    """A joint's operating mode is one its servo has, with the currents it needs."""
    if j.mode == "current_position":
        if servo.current_position_mode is None:
            src.problem(path + ("mode",), f"the {servo.name} has no current-based position mode "
                        "(no current sensing)", j.mode, "position, or a servo with Goal Current "
                        "(e.g. XM430, XL330)")
        elif j.goal_current is None:
            src.problem(path + ("goal_current",), "current_position mode needs a goal current",
                        None, "goal_current: the most current toward the goal [A], e.g. 0.5")
    elif j.goal_current is not None:
        src.problem(path + ("goal_current",), "a goal current only acts in current_position "
                    "mode", j.goal_current, "mode: current_position, or no goal_current")
    if (j.current_limit is not None or j.goal_current is not None) and \
            not servo.has("current_limit") and j.mode == "position":
        src.problem(path + ("current_limit",), f"the {servo.name} has no Current Limit",
                    j.current_limit, "no current_limit for this servo")
    if j.goal_current is not None and j.current_limit is not None and \
            j.goal_current > j.current_limit:
        src.problem(path + ("goal_current",), "above the joint's current_limit", j.goal_current,
                    f"≤ current_limit {j.current_limit:g} A")


def _check_speeds(loaded: LoadedConfig) -> None:
    """Every speed in the config is one the servos can reach: at most their no-load speed (a
    joint's own servo for its limit, the slowest servo for what every joint does at once)."""
    cfg, src = loaded.config, loaded.src
    for name, servo in loaded.servos.items():
        vmax, scale = cfg.joints[name].max_velocity, cfg.joints[name].scale
        if vmax is not None and scale is not None and vmax > servo.max_speed * scale:
            src.problem(("joints", name, "max_velocity"), "faster than the joint's servo can "
                        "turn", vmax, f"≤ {servo.max_speed:.3f} rad/s, the no-load speed of "
                        f"its {servo.name}" if scale == 1 else
                        f"≤ {servo.max_speed * scale:.4g}, the no-load speed of its {servo.name}"
                        f" times scale {scale:g}")
    if not loaded.servos:
        return
    slowest = min(loaded.servos, key=lambda n: loaded.servos[n].max_speed)
    bound = loaded.servos[slowest].max_speed
    ctl = cfg.control
    for path, value, what in (
            (("control", "start", "ramp_velocity"), ctl.start.ramp_velocity,
             "every joint ramps at this speed"),
            (("control", "compliance", "max_rate"), ctl.compliance.max_rate,
             "every joint's goal may lead at this rate")):
        if value > bound:
            src.problem(path, f"faster than the slowest servo can turn ({what})", value,
                        f"≤ {bound:.3f} rad/s, the no-load speed of the "
                        f"{loaded.servos[slowest].name} of joint {slowest}")


DEFAULT_BUS = "bus"  # the name of the one bus a config's `bus:` key describes
_BUS_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")


def bus_specs(cfg: RobotConfig) -> dict[str, BusSpec]:
    """The physical buses by name, in config order: `buses`, or the one `bus` (named "bus")."""
    return dict(cfg.buses) if cfg.buses else {DEFAULT_BUS: cfg.bus}


def joint_bus(cfg: RobotConfig, joint: JointSpec) -> str:
    """The name of the bus a joint's servo is on: its `bus`, else the only one ('' when there
    are several and it names none: a config problem)."""
    if joint.bus is not None:
        return joint.bus
    names = list(bus_specs(cfg))
    return names[0] if len(names) == 1 else ""


def _check_gains(loaded: LoadedConfig) -> None:
    """Every `joints.<j>.gains` key is a gain of the joint's servo model, every value within its
    register's range (robotd/servos/model.py: the model's `gains`)."""
    cfg, src = loaded.config, loaded.src
    for name, servo in loaded.servos.items():
        for key, value in cfg.joints[name].gains.items():
            path = ("joints", name, "gains", key)
            if src.has_problem(path):
                continue
            gain = servo.gains.get(key)
            if gain is None:
                keys = ", ".join(servo.gain_keys)
                src.problem(path, f"not a gain of the {servo.name}", key,
                            (f"one of {keys}" if keys else "no gains (this model has none)")
                            + did_you_mean(key, servo.gain_keys))
            elif not gain.minimum <= value <= gain.maximum:
                src.problem(path, f"outside the {servo.name}'s {key} register range", value,
                            f"an integer in [{gain.minimum}, {gain.maximum}] ({gain.unit}; "
                            f"factory value {gain.default})")


def _check_bus(loaded: LoadedConfig) -> None:
    """Every bus (baud rate, return delay, a port of its own), the servos' protocol against
    their bus's, and each joint's `bus` naming one (required when there are several)."""
    cfg, src = loaded.config, loaded.src
    raw = src.data if isinstance(src.data, dict) else {}
    if cfg.buses is not None and "bus" in raw:
        src.problem(("buses",), "give either `bus` (one bus) or `buses` (several, by name), "
                    "not both", expected="bus: {port: …} or buses: {NAME: {port: …}, …}")
    if cfg.buses is not None and not cfg.buses and not src.has_problem(("buses",)):
        src.problem(("buses",), "no bus", {}, "at least one NAME: {port: …, baudrate: …}")
    specs = bus_specs(cfg)
    multi = cfg.buses is not None
    ports: dict[str, str] = {}
    for bus_name, bus in specs.items():
        path = ("buses", bus_name) if multi else ("bus",)
        if multi and not _BUS_NAME.fullmatch(bus_name):
            src.problem(path, "not a bus name", bus_name,
                        "1 to 32 letters, digits, '_' or '-' (it is used on the command line: "
                        "--port NAME=PATH)")
        allowed = _P2_BAUDS if bus.protocol == 2.0 else _P1_BAUDS
        if bus.baudrate not in allowed:
            src.problem(path + ("baudrate",), f"not a Protocol {bus.protocol} baud rate",
                        bus.baudrate, "one of " + ", ".join(str(b) for b in sorted(allowed)))
        if bus.return_delay % 2:
            src.problem(path + ("return_delay",), "not a multiple of 2 µs", bus.return_delay,
                        "an even number of µs")
        if bus.port in ports:
            src.problem(path + ("port",), f"the same port as bus {ports[bus.port]}", bus.port,
                        "one serial device per bus")
        else:
            ports[bus.port] = bus_name
    for name, j in cfg.joints.items():
        path = ("joints", name)
        bus_name = joint_bus(cfg, j)
        if not bus_name:
            src.problem(path, "no `bus`: required when there are several buses",
                        expected="bus: " + " or ".join(specs))
            continue
        if bus_name not in specs:
            src.problem(path + ("bus",), "no such bus", bus_name,
                        expected_name("a bus under `buses`" if multi else
                                      f"{DEFAULT_BUS!r} (the one `bus`), or several under "
                                      "`buses`", bus_name, specs))
            continue
        bus, servo = specs[bus_name], loaded.servos.get(name)
        if servo is not None and servo.protocol != bus.protocol:
            where = f"buses.{bus_name}.protocol" if multi else "bus.protocol"
            src.problem(path + ("servo",), f"{servo.name} speaks Protocol "
                        f"{servo.protocol}, the bus{f' {bus_name}' if multi else ''} is set to "
                        f"{bus.protocol}", servo.name,
                        f"a Protocol {bus.protocol} servo, or {where}: {servo.protocol}")


def _check_network(loaded: LoadedConfig) -> None:
    """`network:` (endpoints, ROS names, security files): robotd.config.network."""
    if loaded.config.network is not None:
        check_network(loaded.config.network, loaded.src, loaded.base_dir)


def _check_leader(loaded: LoadedConfig) -> None:
    """`leader.axes`: each of the leader's axes x, y, z once (signed), so the mapping is a
    rotation or a reflection of the leader's axes, never a projection."""
    axes = getattr(loaded.config.leader, "axes", None)
    if (isinstance(axes, list) and len(axes) == 3 and all(isinstance(a, str) for a in axes)
            and not loaded.src.has_problem(("leader", "axes"))):
        named = sorted(a.lstrip("-") for a in axes)
        if named != ["x", "y", "z"]:
            loaded.src.problem(("leader", "axes"), "each of the leader's axes once", list(axes),
                               "x, y and z in some order, each with or without a minus sign "
                               "(default [x, y, z])")


def _contact_polygon(contact: ContactSpec, path: tuple, src: Source) -> np.ndarray | None:
    if (contact.polygon is None) == (contact.rectangle is None):
        if src.has_problem(path):
            return None
        src.problem(path, "give exactly one of `polygon` and `rectangle`",
                    expected="polygon: [[x, y], ...] or rectangle: {size: [lx, ly]}")
        return None
    if contact.rectangle is not None:
        if contact.rectangle.size is None:
            return None
        (lx, ly), (cx, cy) = contact.rectangle.size, contact.rectangle.center
        return np.array([[cx + sx * lx / 2, cy + sy * ly / 2]
                         for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
    return convex_polygon(np.array(contact.polygon, dtype=float), path + ("polygon",), src)


def convex_polygon(pts: np.ndarray, path: tuple, src: Source) -> np.ndarray | None:
    """Check that corners form a convex polygon (either winding); return them counter-clockwise."""
    k = len(pts)
    nxt = np.roll(pts, -1, axis=0)
    edges = nxt - pts
    e2 = np.roll(edges, -1, axis=0)
    cross = edges[:, 0] * e2[:, 1] - edges[:, 1] * e2[:, 0]
    dot = np.sum(edges * e2, axis=1)
    turning = float(np.sum(np.arctan2(cross, dot)))  # ±2π once around for a simple polygon
    area = 0.5 * float(np.sum(pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1]))
    same_side = np.all(cross >= -1e-12) or np.all(cross <= 1e-12)
    if abs(area) < 1e-10 or not same_side or abs(abs(turning) - 2 * np.pi) > 1e-6:
        src.problem(path, "sole polygon is not convex (or is degenerate)",
                    [list(map(float, p)) for p in pts],
                    f"{k} corners of a convex polygon with non-zero area, in order")
        return None
    return pts if area > 0 else pts[::-1].copy()
