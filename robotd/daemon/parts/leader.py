"""Leader–follower teleoperation (`robotd run --leader LEADER_CONFIG`): a second arm (the leader),
its servos torque off, moved by a person, read on its own bus at the loop rate. The follower
follows it in one of two ways (the follower config's `leader.follow`; `auto` by default):

- **Joint to joint** (`JointFollower`; `auto` when a follower joint has the name of a leader
  joint): the follower's goals are the leader's joint positions. Each arm's own config maps its
  ticks to joint positions (direction, offset, scale per joint): two twin arms calibrated in
  their own configs agree joint for joint, grippers included. A follower joint follows the
  leader joint of the same name (the follower's other joints keep their choreography), clamped
  to the follower's range and paced by its speed limit, so nothing jumps: torque comes on with
  the usual start-up ramp from the follower's present pose, and from there it moves toward the
  leader at most at its joints' speeds.
- **Tool** (`ToolFollower`; `auto` when no joint is shared, a dissimilar follower such as a
  humanoid following an arm): the leader's tool position by forward kinematics on its own
  model, its displacement since following began (scaled, axes mapped: robotd.motion.teleop)
  moves one Cartesian track of the follower's choreography (`leader.track` or
  `--leader-track`) as a live target, paced to `leader.max_speed` and reached over
  `leader.smoothing` s each tick. The follower's solver does the rest: balance, the consistency
  check (the track gives way, never a contact), a target out of reach left as a tracking error.

A leader that stops answering (no complete read for longer than the leader config's
`fault.reply_window`, or its bus gone) holds the follower where it is (joints: the goals;
tool: the track's target), said once in the log; the follower does not fault. When the leader
answers again, the follower goes on following it (paced, so it catches up without a jump).

A part of the daemon (robotd.daemon.part), registered only with `--leader`: joint to joint,
each running tick's goals pass through its `shape_goals` hook, which reads the leader and
returns what the follower is sent this tick; tool following, its `before_step` hook reads the
leader and sets the track's target before that tick's solve. Its bus closes with the daemon
(`on_close`).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from robotd.bus.base import Bus, BusError, BusGone, Present
from robotd.config.schema import LeaderSpec
from robotd.core.errors import UserError
from robotd.daemon.buses import build_bus
from robotd.daemon.part import Kernel, Part
from robotd.model import load_robot
from robotd.model.robot import Robot
from robotd.motion.teleop import Pacer, ToolKinematics, ToolMapping, follow_track

log = logging.getLogger("robotd")

REOPEN_EVERY = 1.0  # s between attempts to reopen a leader bus that vanished
# Tool following: the longest step one tick makes, in periods. After a stall the kernel steps the
# motion by the time missed (up to LIMITS.catch_up_seconds) to keep a choreography's clock; a
# follower has no clock to keep (the leader is its clock: the target is where the leader is now),
# so a stall delays the follower's plan instead of stepping it further.
MAX_STEP_PERIODS = 1


class LeaderArm(Part):
    """The leader arm of a follower daemon (`daemon`, the kernel: its joints in goal order are
    the follower's), `leader` the leader's robot and `bus` the leader's bus (not yet open): its
    bus, its readings and its silence. `follows`: what the start-up line says is followed;
    `held`: what the silence line says is held."""

    held = "its pose"

    def __init__(self, daemon: Kernel, leader: Robot, bus: Bus):
        super().__init__(daemon)
        self.daemon = daemon
        self.robot = leader
        self.bus = bus
        self.window = leader.config.control.fault.reply_window
        self.target: np.ndarray | None = None  # the leader's last complete reading (bus order)
        self.read_at: float | None = None  # clock time of that reading
        self.holding = False  # silent leader: the follower held
        self.open_ = False
        self._next_open = 0.0
        self.reads = 0
        self.misses = 0
        self.follows = ""

    # --- the leader's bus -----------------------------------------------------------------
    def open(self) -> None:
        """Open the leader's bus, find every servo, make sure their torque is off (a person
        moves them); BusError (one line) when a servo is missing or of the wrong model."""
        self.bus.open()
        self.open_ = True
        self.bus.ping_all()
        self.bus.torque(False)
        log.info("leader %s: %d servos on %s, torque off; the follower follows %s",
                 self.robot.name, len(self.bus.joints), getattr(self.bus, "port_name", "?"),
                 self.follows)

    def close(self) -> None:
        """Close the leader's bus (idempotent)."""
        if self.open_:
            self.bus.close()
            self.open_ = False

    def read(self) -> Present | None:
        """One read of every leader servo now (bounded: a silent servo never stretches the
        tick beyond a third of the period); None when the bus failed."""
        now = self.daemon.clock.now()
        if not self.open_:
            if now < self._next_open:
                return None
            self._next_open = now + REOPEN_EVERY
            try:
                self.open()
            except BusError as exc:
                log.debug("leader bus: %s", exc)
                self.close()
                return None
        try:
            self.bus.read_budget(self.daemon.period / 3)
            return self.bus.read_present()
        except BusGone as exc:
            log.debug("leader bus gone: %s", exc)
            self.close()
            self._next_open = now + REOPEN_EVERY
        except BusError as exc:
            log.debug("leader read: %s", exc)
        return None

    def poll(self) -> np.ndarray | None:
        """Read the leader this tick: its last complete reading (every servo, bus order; a
        failed read within the reply window keeps the one before), or None while it has been
        silent beyond its reply window (said once) and until it answers again."""
        now = self.daemon.clock.now()
        present = self.read()
        self.reads += 1
        if present is not None and not present.missing and np.all(np.isfinite(
                present.positions)):
            self.target, self.read_at = np.array(present.positions, dtype=float), now
            if self.holding:
                log.info("leader %s answers again: the follower follows it", self.robot.name)
                self.holding = False
        else:
            self.misses += 1
        if self.read_at is None or now - self.read_at > self.window:
            if not self.holding:
                log.warning("leader %s silent for more than %.0f ms: the follower holds %s",
                            self.robot.name, 1e3 * self.window, self.held)
                self.holding = True
            return None
        if self.holding:  # silent, still within the window: nothing new to follow
            return None
        return self.target

    def on_close(self) -> None:
        self.close()


class JointFollower(LeaderArm):
    """Joint to joint: each follower joint of a leader joint's name follows it."""

    def __init__(self, daemon: Kernel, leader: Robot, bus: Bus):
        super().__init__(daemon, leader, bus)
        by_name = {j.name: k for k, j in enumerate(bus.joints)}
        follower = daemon.joints
        pairs = [(k, by_name[j.name]) for k, j in enumerate(follower) if j.name in by_name]
        if not pairs:
            raise UserError(f"--leader {leader.path}: none of its joints ("
                            f"{', '.join(j.name for j in bus.joints)}) is a joint of the "
                            f"follower (expected joints of the same names: "
                            f"{', '.join(j.name for j in follower)}; or leader.follow: tool)")
        self.index = np.array([k for k, _ in pairs], dtype=int)  # follower goal indices
        self.source = np.array([m for _, m in pairs], dtype=int)  # leader bus indices
        self.names = [follower[k].name for k in self.index]
        self.speed = np.array([follower[k].max_velocity for k in self.index])
        self.follows = ", ".join(self.names)

    def shape_goals(self, planned: np.ndarray) -> np.ndarray:
        """This tick's follower goals: the leader's joints where it answered (paced and clamped),
        the last goals held when it has been silent beyond its reply window."""
        d = self.daemon
        reading = self.poll()
        last = d.goals
        if reading is None:
            return last.copy()
        goals = np.array(planned, dtype=float)
        want = np.clip(reading[self.source], d.lower[self.index], d.upper[self.index])
        step = self.speed * d.period
        goals[self.index] = last[self.index] + np.clip(want - last[self.index], -step, step)
        return goals


class ToolFollower(LeaderArm):
    """Tool following: the leader tool's displacement moves the follower's track `track`
    (robotd.motion.teleop), as the config's `leader` section says (`spec`)."""

    def __init__(self, daemon: Kernel, leader: Robot, bus: Bus, track: str, spec: LeaderSpec):
        super().__init__(daemon, leader, bus)
        self.kin = ToolKinematics(leader, spec.tool, [j.name for j in bus.joints])
        self.mapping = ToolMapping.from_axes(spec.axes, spec.scale)
        self.track = track
        self.smoothing = spec.smoothing
        self.max_speed = spec.max_speed
        self.held = f"the target of {track} where it is"
        self.follows = (f"its {spec.tool} with {track} (scale {spec.scale:g}, axes "
                        f"{', '.join(spec.axes)})")
        self.origin: np.ndarray | None = None  # the leader's tool when following (re)began
        self.start: np.ndarray | None = None  # the track's target then (its own coordinates)
        self.pacer: Pacer | None = None  # the follower's displacement, paced
        self.sent: np.ndarray | None = None  # the last target given to the track
        self.refused = False  # a target was refused (said once until one is taken again)
        self.following = False  # the last tick followed (else: begin anew at the next)
        self.enabled = True  # the running motion has the track

    def before_step(self, dt: float) -> float:
        """Before the solve of a running tick: read the leader, its tool's displacement (paced)
        on the track's target where following began, handed to the track as a live target. The
        step after a stall is at most MAX_STEP_PERIODS periods (the time beyond is not made up:
        the follower's motion time runs behind the clock by it)."""
        k = self.daemon
        motion = k.motion
        if k.state != "running" or motion is None or motion.paused or not self.enabled:
            self.following = False
            return dt
        dt = min(dt, MAX_STEP_PERIODS * k.period)
        reading = self.poll()
        if reading is None:  # silent: the target stays where it is
            return dt
        tool = self.kin.position(reading)
        if not self.following:
            self.begin(motion, tool)
        assert self.pacer is not None and self.origin is not None and self.start is not None
        offset = self.pacer.step(self.mapping(tool - self.origin), dt)
        value = self.start.copy()
        value[:3] += offset
        if self.sent is not None and np.array_equal(value, self.sent):
            return dt
        try:
            motion.set_target(self.track, value, self.smoothing)
        except UserError as exc:
            if not self.refused:
                log.warning("leader %s: %s; the target of %s stays where it is",
                            self.robot.name, " ".join(exc.lines), self.track)
                self.refused = True
            return dt
        self.refused = False
        self.sent = value
        return dt

    def begin(self, motion: Any, tool: np.ndarray) -> None:
        """Following (re)begins: from the leader's tool now and the track's target now (after
        the start-up ramp, a pause, a hold or a fault: what the leader did meanwhile is not
        followed)."""
        track = motion.track(self.track)
        self.start = np.array(track.trajectory.sample(motion.t).value, dtype=float)
        self.origin = tool.copy()
        self.pacer = Pacer(np.zeros(3), self.max_speed)
        self.sent = None
        self.following = True
        log.info("leader %s: %s follows its %s from (%.4f, %.4f, %.4f) m", self.robot.name,
                 self.track, self.kin.tool, *tool)

    def on_swap(self, motion: Any) -> None:
        """A loaded choreography: followed anew if it has the track, else no longer."""
        self.following = False
        self.enabled = self.track in [t.name for t in motion.tracks]
        if not self.enabled:
            log.warning("leader %s: %s has no track %s: the leader is no longer followed",
                        self.robot.name, motion.choreography.name, self.track)


def follow_mode(spec: LeaderSpec, follower: list, leader: list, track: str | None) -> str:
    """`joints` or `tool`: the config's `leader.follow`, or for `auto`, tool when a track is
    named on the command line or no follower joint has a leader joint's name."""
    if spec.follow == "joints" and track is not None:
        raise UserError(f"--leader-track {track}: the follower's config says leader.follow: "
                        "joints (the leader's joints lead, not its tool)")
    if spec.follow != "auto":
        return spec.follow
    shared = {j.name for j in follower} & {j.name for j in leader}
    return "tool" if track is not None or not shared else "joints"


def attach_leader(daemon: Kernel, path: str, port: str | None,
                  track: str | None = None) -> LeaderArm:
    """`--leader PATH [--leader-port PORT] [--leader-track TRACK]`: the leader arm's config, its
    bus, hooked into the daemon (opened here: a missing leader is a one-line error before
    anything moves). Tool following adds the track to the daemon's choreography when it is a
    frame (before the motion is built)."""
    robot = load_robot(path)
    bus, _ = build_bus(robot, [port] if port else None)
    spec: LeaderSpec = daemon.robot.config.leader
    part: LeaderArm
    if follow_mode(spec, daemon.joints, bus.joints, track) == "joints":
        part = JointFollower(daemon, robot, bus)
    else:
        name = track or spec.track
        where = "--leader-track" if track else f"{daemon.robot.path}: leader.track"
        if name is None:
            raise UserError(f"--leader {path}: no joint of the follower has a leader joint's "
                            "name: name the follower's track or frame the leader's tool moves "
                            f"(leader.track in {daemon.robot.path}, or --leader-track)")
        assert daemon.motion is None, "before the motion is built"
        daemon.choreography = follow_track(daemon.robot, daemon.choreography, name, where)
        part = ToolFollower(daemon, robot, bus, name, spec)
    part.open()
    daemon.register(part)
    return part
