"""The robot config file, one dataclass per mapping. Every key has a doc, unit and default; the
The docs' config reference is generated from these (`robotd check --reference`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from robotd.core.bounds import LIMITS
from robotd.core.validation import spec

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass
class JointOrigin:
    type: Literal["revolute", "prismatic", "fixed"] = spec(doc="joint type")
    name: str | None = spec(None, doc="joint name (default: the child link's name)")
    axis: Vec3 = spec((0.0, 0.0, 1.0), ge=-1e3, le=1e3,
                      doc="joint axis in the joint frame (normalised)")
    xyz: Vec3 = spec((0.0, 0.0, 0.0), unit="m", ge=-100, le=100,
                     doc="joint frame origin in the parent link frame")
    rpy: Vec3 = spec((0.0, 0.0, 0.0), unit="rad", ge=-7, le=7,
                     doc="joint frame roll-pitch-yaw in the parent")
    limit: Vec2 | None = spec(None, unit="rad or m",
                              doc="model position limits [lower, upper] (default ±2π / ±1 m)")
    max_velocity: float = spec(10.0, unit="rad/s or m/s", gt=0, doc="model velocity limit")
    max_effort: float = spec(10.0, unit="N·m or N", gt=0, doc="model effort limit")


@dataclass
class LinkSpec:
    name: str = spec(doc="link name (unique)")
    parent: str | None = spec(None, doc="parent link; exactly one link (the root) has none")
    joint: JointOrigin | None = spec(None, doc="joint to the parent (required unless root)")
    mass: float = spec(0.0, unit="kg", ge=0, le=1e4, doc="link mass")
    com: Vec3 = spec((0.0, 0.0, 0.0), unit="m", ge=-100, le=100,
                     doc="centre of mass in the link frame")
    inertia: tuple[float, float, float, float, float, float] = spec(
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), unit="kg·m²", ge=-1e4, le=1e4,
        doc="rotational inertia about the CoM, link axes: [ixx, ixy, ixz, iyy, iyz, izz]")


@dataclass
class ModelSpec:
    urdf: str | None = spec(None, doc="URDF file, relative to the config file (or give `links`)")
    links: list[LinkSpec] | None = spec(None, doc="inline kinematic tree (or give `urdf`)",
                                        max_len=LIMITS.urdf_links, max_len_name="urdf_links")
    fixed_base: bool = spec(False, doc="true for arms bolted down; false adds a free-flyer root")


@dataclass
class FrameSpec:
    parent: str = spec(doc="link (body frame) the frame is fixed to")
    xyz: Vec3 = spec((0.0, 0.0, 0.0), unit="m", ge=-100, le=100,
                     doc="offset in the parent link frame")
    rpy: Vec3 = spec((0.0, 0.0, 0.0), unit="rad", ge=-7, le=7,
                     doc="orientation in the parent link frame")


@dataclass
class RectangleSpec:
    size: Vec2 = spec(doc="sole length (frame x) and width (frame y)", unit="m", gt=0, le=10)
    center: Vec2 = spec((0.0, 0.0), unit="m", ge=-10, le=10,
                        doc="rectangle centre in the frame's xy plane")


@dataclass
class ContactSpec:
    frame: str = spec(doc="frame whose xy plane is the sole (its z axis the sole normal)")
    polygon: list[Vec2] | None = spec(None, unit="m", min_len=3, ge=-10, le=10,
                                      doc="sole corners in the frame's xy plane (convex)")
    rectangle: RectangleSpec | None = spec(None, doc="or a rectangular sole")
    mu: float = spec(0.5, gt=0, doc="friction coefficient")
    active: bool = spec(True, doc="in contact at start")


@dataclass
class PairSpec:
    id: int = spec(doc="Dynamixel id of the second servo on the joint", ge=0, le=252)
    direction: Literal[1, -1] = spec(
        -1, doc="+1 when its ticks grow with the joint angle (-1: it faces the first servo, "
                "as on a two-servo shoulder)")
    offset: float = spec(0.0, unit="rad or m", ge=-7, le=7,
                         doc="joint position at this servo's centre tick")
    tolerance: float = spec(0.05, unit="rad or m", gt=0, le=1,
                            doc="the most the two servos' readings of the joint may differ; "
                                "longer than `fault.reply_window` beyond it is a fault")


@dataclass
class JointSpec:
    id: int = spec(doc="Dynamixel id", ge=0, le=252)
    servo: str = spec(doc="servo model name, e.g. XM430-W350, XL330-M288, MX-28(2.0), AX-12A")
    range: Vec2 = spec(unit="rad", ge=-100, le=100,
                       doc="allowed joint range [min, max] (goals never leave it)")
    direction: Literal[1, -1] = spec(1, doc="+1 when servo ticks grow with the joint angle")
    offset: float = spec(0.0, unit="rad or m", ge=-7, le=7,
                         doc="joint position at the servo's centre tick")
    scale: float = spec(1.0, unit="rad/rad or m/rad", gt=0, le=100,
                        doc="transmission between servo and joint: joint motion per radian of "
                            "the servo (a gear train: its ratio, e.g. 0.5 for 2:1 down; a belt, "
                            "rack or lead screw driving a prismatic joint: metres per servo "
                            "radian). joint = offset + direction · scale · servo angle")
    max_velocity: float | None = spec(None, unit="rad/s or m/s", gt=0,
                                      doc="joint speed limit (default: the servo's no-load speed "
                                          "times scale)")
    mode: Literal["position", "current_position"] = spec(
        "position", doc="the servo's operating mode: position (Operating Mode 3), or "
                        "current_position (current-based position, Operating Mode 5: it goes to "
                        "its goal as in position mode but pushes with at most `goal_current`, "
                        "e.g. a gripper holding what it closed on; X series with current "
                        "sensing)")
    goal_current: float | None = spec(None, unit="A", gt=0, le=20,
                                      doc="current_position mode: the most current the servo "
                                          "drives toward its goal (Goal Current; required)")
    current_limit: float | None = spec(None, unit="A", gt=0, le=20,
                                       doc="Current Limit written at start-up (EEPROM; default "
                                           "the servo's own): goal_current stays within it")
    pair: PairSpec | None = spec(
        None, doc="a second servo driving the same joint (same model, same bus): both get "
                  "their goal in the same Sync Write, both are read, and their disagreement "
                  "is a fault")
    bus: str | None = spec(None, doc="the bus (a name under `buses`) the servo is on; required "
                                     "when there are several, default the only one")
    gains: dict[str, int] = spec(
        doc="servo gains written at start-up, register values in the servo's own units (omitted "
            "keys keep the servo's factory value): X series and MX(2.0) p, i, d (Position P/I/D "
            "Gain); MX(1.0) and XL-320 p, i, d (P/I/D Gain); AX margin, slope, punch (CW and CCW "
            "Compliance Margin and Slope, Punch)", factory=dict)


@dataclass
class BusSpec:
    port: str = spec("/dev/ttyUSB0", doc="serial device of the USB adapter")
    baudrate: int = spec(1_000_000, unit="bit/s", doc="bus baud rate (must be one the servos use)")
    protocol: Literal[1.0, 2.0] = spec(2.0, doc="Dynamixel protocol version")
    latency_timer: int = spec(1, unit="ms", ge=0, le=255,
                              doc="USB adapter latency timer expected (warned above 1 ms)")
    return_delay: int = spec(0, unit="µs", ge=0, le=508,
                             doc="Return Delay Time written at start-up (multiples of 2 µs)")


@dataclass
class GainSpec:
    kp: float = spec(unit="1/s²", ge=0, doc="position feedback gain")
    kd: float = spec(unit="1/s", ge=0, doc="velocity feedback gain")


def _gains(kp: float, kd: float):  # noqa: ANN202 - a default factory
    return lambda: GainSpec(kp, kd)


@dataclass
class GainsSpec:
    contact: GainSpec = spec(doc="contact rows (feet held in place)", factory=_gains(25.0, 10.0))
    track: GainSpec = spec(doc="default for choreography tracks", factory=_gains(100.0, 20.0))
    com: GainSpec = spec(doc="centre-of-mass track", factory=_gains(50.0, 14.0))
    posture: GainSpec = spec(doc="posture level (joints toward nominal)",
                             factory=_gains(25.0, 10.0))


@dataclass
class BalanceSpec:
    com_weight: float = spec(3.0, ge=0, doc="weight of the horizontal CoM track (hand = 1)")
    base_weight: float = spec(0.3, ge=0, doc="weight of the base link's pitch and yaw, held where "
                                             "they start (track level; 0: not held)")
    posture_weight: float = spec(0.2, ge=0, doc="weight of the posture level")
    zmp_margin: float = spec(0.015, unit="m", ge=0, le=0.5,
                             doc="ZMP kept this far inside the support polygon (corrected when "
                                 "nearer the edge: the servos never follow a plan exactly)")
    capture_margin: float = spec(0.015, unit="m", ge=0,
                                 doc="capture point kept this far inside the support polygon")
    capture_target: float = spec(0.030, unit="m", ge=0,
                                 doc="steering target of the capture point inside the polygon")
    capture_gain: float = spec(1.5, ge=0, doc="capture-point steering gain k")
    max_tilt: float | None = spec(0.26, unit="rad", gt=0, le=3.1,
                                  doc="the base link never leans further from upright (null: "
                                      "no limit)")


@dataclass
class ComplianceSpec:
    compensate: bool = spec(True, doc="goals lead the planned angles by the servos' deflection "
                                      "under the planned torques, (τ + damping·v)/kp")
    gain: float = spec(1.0, ge=0, le=1.5, doc="share of that deflection compensated")
    max_rate: float = spec(2.0, unit="rad/s", gt=0, le=100,
                           doc="fastest change of the lead (a stepped acceleration never steps "
                               "a goal)")


@dataclass
class StartSpec:
    ramp_velocity: float = spec(0.5, unit="rad/s", gt=0,
                                doc="joint speed of the ramp from the present to the initial pose")
    ramp_timeout: float = spec(20.0, unit="s", gt=0, le=600, doc="longest allowed start-up ramp")


@dataclass
class StopSpec:
    action: Literal["rest", "hold"] = spec("rest", doc="ramp to rest_posture, or hold the pose")
    torque: Literal["off", "keep"] = spec("off", doc="torque after stopping")
    rest_posture: dict[str, float] | None = spec(None, unit="rad",
                                                 doc="joint → angle (default: nominal_posture)")
    timeout: float = spec(10.0, unit="s", gt=0, le=60,
                          doc="longest allowed stop (under systemd, keep TimeoutStopSec above it)")


@dataclass
class FaultSpec:
    reply_window: float = spec(0.1, unit="s", gt=0,
                               doc="missing servo replies for this long → faulted")
    action: Literal["hold", "torque_off"] = spec("hold", doc="what a fault does to the servos")
    max_hold: float | None = spec(1.0, unit="s", gt=0, le=60,
                                  doc="the plan holding its pose (no tick the solver could "
                                      "integrate) this long on end → faulted (never when null)")
    bus_watchdog: float | None = spec(None, unit="s", gt=0, le=2.54,
                                      doc="servo-side Bus Watchdog: servos stop by themselves "
                                          "when no goal arrives for this long (off when null)")


@dataclass
class FilesSpec:
    choreographies: str = spec(
        "/var/lib/robotd/choreographies",
        doc="directory the socket's `load` may read from (relative paths resolve here; a path "
            "outside it is refused)")
    recordings: str = spec(
        "/var/lib/robotd/recordings",
        doc="directory the socket's `record start` writes into (relative paths resolve here; a "
            "path outside it is refused)")


@dataclass
class ControlSpec:
    rate_hz: float = spec(200.0, unit="Hz", ge=1, le=2000, doc="control loop rate")
    read_every: int = spec(1, ge=1, le=1000, doc="read present positions every k ticks")
    nullspace_damping: float = spec(2.0, unit="1/s", ge=0, doc="K_D damping the null space")
    max_acceleration: float = spec(100.0, unit="rad/s²", gt=0, le=1e4,
                                   doc="largest joint acceleration the solver asks for")
    brake_acceleration: float = spec(20.0, unit="rad/s²", gt=0, le=1e4,
                                     doc="deceleration at which joints brake toward a range bound")
    sr_k0: float = spec(0.01, ge=0, doc="SR-inverse damping k0")
    sr_w0: float = spec(0.001, gt=0, doc="SR-inverse manipulability threshold w0")
    solver: Literal["native", "python"] = spec(
        "native", doc="the solver tick: native (the compiled core, robotd.solver._native) or "
                      "python (the reference it is tested against)")
    gains: GainsSpec = spec(doc="feedback gains", factory=GainsSpec)
    balance: BalanceSpec = spec(doc="balance (CoM, posture, capture point)", factory=BalanceSpec)
    compliance: ComplianceSpec = spec(doc="servo sag compensation (feed-forward)",
                                      factory=ComplianceSpec)
    nominal_posture: dict[str, float] = spec(
        unit="rad", factory=dict,
        doc="joint → angle of the standing pose (others 0, or the range centre if 0 is outside)")
    start: StartSpec = spec(doc="start-up behaviour", factory=StartSpec)
    stop: StopSpec = spec(doc="stop behaviour", factory=StopSpec)
    fault: FaultSpec = spec(doc="fault handling", factory=FaultSpec)
    socket: str = spec("/run/robotd/robotd.sock", doc="control socket path (robotctl)")
    files: FilesSpec = spec(doc="where files read or written on a client's behalf may be",
                            factory=FilesSpec)


@dataclass
class SimActuatorSpec:
    kp: float | None = spec(None, unit="N·m/rad", gt=0, le=1e6,
                            doc="position gain (default: from the servo model)")
    torque: float | None = spec(None, unit="N·m", gt=0, le=1e5,
                                doc="torque limit (default: the servo's stall torque)")
    damping: float | None = spec(None, unit="N·m·s/rad", ge=0, le=1e5,
                                 doc="joint damping (default: stall torque / no-load speed)")
    armature: float | None = spec(None, unit="kg·m²", ge=0, le=100,
                                  doc="reflected rotor inertia (default: from the servo model)")
    frictionloss: float | None = spec(None, unit="N·m", ge=0, le=1e4,
                                      doc="dry friction (default: 0.75 % of the stall torque)")


@dataclass
class SimSpec:
    mjcf: str | None = spec(None, doc="MJCF model to simulate instead of the one built from this "
                                      "config (joints matched by name), relative to the config")
    timestep: float = spec(0.001, unit="s", gt=0, le=0.01, doc="physics step")
    actuator: SimActuatorSpec = spec(
        doc="overrides of the servo-derived actuator figures, for every joint (e.g. a human-size "
            "figure no servo could carry)", factory=SimActuatorSpec)
    joints: dict[str, SimActuatorSpec] = spec(
        doc="per-joint overrides (joint → figures), over `actuator`", factory=dict)


@dataclass
class NetworkTlsSpec:
    certificate: str | None = spec(None, doc="this daemon's certificate (PEM), relative to the "
                                             "config; shown to the peers it meets")
    private_key: str | None = spec(None, doc="the certificate's private key (PEM), relative to "
                                             "the config")
    root_ca: str | None = spec(None, doc="the CA (PEM) peers' certificates must be signed by, "
                                         "relative to the config")
    mutual: bool = spec(False, doc="peers must show a certificate signed by `root_ca` (mutual "
                                   "TLS): peers without one are refused")


@dataclass
class NetworkSecuritySpec:
    commands: Literal["none", "authenticated", "any"] = spec(
        "none", doc="who may send commands (targets, load, pause, hold, resume, torque, record, "
                    "shutdown): none (publish only; the command queryable answers status "
                    "only), authenticated (every link is authenticated: needs `users` or "
                    "`tls.mutual`), any (any peer that can connect)")
    user: str | None = spec(None, doc="zenoh user name this daemon authenticates with when it "
                                      "connects (with `password_file`)")
    password_file: str | None = spec(None, doc="file holding that user's password (one line), "
                                               "relative to the config")
    users: str | None = spec(None, doc="zenoh user/password dictionary (`user:password` per "
                                       "line), relative to the config: only these peers may "
                                       "link to this daemon")
    tls: NetworkTlsSpec | None = spec(None, doc="TLS (endpoints tls/HOST:PORT)")


@dataclass
class NetworkSpec:
    enabled: bool = spec(False, doc="open a zenoh session (ROS 2 over rmw_zenoh) beside the "
                                    "control socket")
    mode: Literal["peer", "client"] = spec("peer", doc="zenoh mode: peer (links to peers and "
                                                       "routers) or client (through one router)")
    listen: list[str] = spec(doc="endpoints this daemon listens on (peer mode), e.g. "
                                 "tcp/127.0.0.1:7448 (port 0: any free port)",
                             factory=lambda: ["tcp/127.0.0.1:0"],
                             max_len=LIMITS.network_endpoints, max_len_name="network_endpoints")
    connect: list[str] = spec(doc="endpoints this daemon connects to (the ROS 2 zenoh router, "
                                  "rmw_zenohd, listens on tcp/127.0.0.1:7447)",
                              factory=lambda: ["tcp/127.0.0.1:7447"],
                              max_len=LIMITS.network_endpoints, max_len_name="network_endpoints")
    multicast_scouting: bool = spec(False, doc="find peers by UDP multicast (off: only the "
                                               "endpoints above)")
    domain_id: int = spec(0, ge=0, le=232, doc="ROS domain id (ROS_DOMAIN_ID)")
    namespace: str = spec("", doc="ROS namespace of the topics, e.g. /op3 (empty: none)")
    node: str = spec("robotd", doc="ROS node name")
    topics: Literal["ros2", "plain"] = spec(
        "ros2", doc="ros2: rmw_zenoh's key expressions, attachments and liveliness tokens (ROS "
                    "2 nodes on rmw_zenoh see the topics); plain: the bare topic names, as "
                    "zenoh-bridge-ros2dds maps them")
    publish_rate: float = spec(20.0, unit="Hz", gt=0, le=LIMITS.network_publish_hz,
                               doc="joint_states, tf, diagnostics and status per second at most")
    target_seconds: float = spec(0.5, unit="s", gt=0, le=LIMITS.target_seconds,
                                 doc="a target from a PoseStamped/PointStamped is reached over "
                                     "this long (the socket's target `duration`)")
    security: NetworkSecuritySpec = spec(doc="authentication, TLS, who may command",
                                         factory=NetworkSecuritySpec)


@dataclass
class LeaderSpec:
    follow: Literal["auto", "joints", "tool"] = spec(
        "auto", doc="how this robot follows a leader arm (`robotd run --leader`): joints (each "
                    "joint follows the leader joint of the same name), tool (the leader's tool "
                    "moves `track`: the leader's tool pose, through the solver), auto (joints "
                    "when a joint of this robot has the name of one of the leader's, else tool)")
    tool: str = spec("tool", doc="tool following: the leader's tool frame (a frame or link of "
                                 "the leader's config)")
    track: str | None = spec(
        None, doc="tool following: the track the leader's tool moves: a position or pose track "
                  "of the choreography, or a frame of this robot (a position track of it is "
                  "added, held where it starts); `--leader-track` overrides")
    scale: float = spec(1.0, gt=0, le=100, doc="tool following: this robot's displacement per "
                                               "metre of the leader tool's (e.g. the ratio of "
                                               "the two arms' lengths)")
    axes: list[Literal["x", "-x", "y", "-y", "z", "-z"]] = spec(
        doc="tool following: the leader's axis (a sign, then x, y or z) each of this robot's "
            "x, y and z moves with, both in their own base frames (x forward, z up)",
        factory=lambda: ["x", "y", "z"], min_len=3, max_len=3)
    max_speed: float = spec(0.5, unit="m/s", gt=0, le=10, doc="tool following: the fastest "
                                                            "the track's target moves (a "
                                                            "jumpy leader is paced)")
    smoothing: float = spec(0.1, unit="s", gt=0, le=5, doc="tool following: each reading's "
                                                          "target is reached over this long "
                                                          "(minimum jerk, continuing from the "
                                                          "last)")


@dataclass
class RobotConfig:
    name: str = spec(doc="robot name")
    model: ModelSpec = spec(doc="kinematics and inertia: `urdf` or inline `links`")
    joints: dict[str, JointSpec] = spec(doc="actuated joint (model name) → servo", factory=dict)
    passive: list[str] = spec(doc="model joints with no servo", factory=list)
    frames: dict[str, FrameSpec] = spec(doc="extra operational frames (hands, soles)",
                                        factory=dict)
    contacts: dict[str, ContactSpec] = spec(doc="named contacts (soles)", factory=dict)
    bus: BusSpec = spec(doc="Dynamixel bus (one bus, named `bus`; or give `buses`)",
                        factory=BusSpec)
    buses: dict[str, BusSpec] | None = spec(
        None, doc="several Dynamixel buses by name (one USB adapter each, served in parallel); "
                  "not with `bus`", max_len=LIMITS.bus_count, max_len_name="bus_count")
    control: ControlSpec = spec(doc="loop and solver settings", factory=ControlSpec)
    choreography: str | None = spec(None, doc="default choreography file, relative to the config")
    sim: SimSpec = spec(doc="physics simulation (`robotd run --sim`, `robotd simulate`)",
                        factory=SimSpec)
    network: NetworkSpec = spec(doc="the zenoh / ROS 2 interface (off by default)",
                                factory=NetworkSpec)
    leader: LeaderSpec = spec(doc="teleoperation: how this robot follows a leader arm "
                                  "(`robotd run --leader`)", factory=LeaderSpec)
