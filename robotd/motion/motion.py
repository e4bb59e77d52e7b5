"""A choreography in motion: the state (t, q, v, active contacts) stepped tick by tick with the
solver and the integrator. `robotd generate` runs it offline; the daemon runs the same object."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robotd.choreography import Choreography
from robotd.core.bounds import LIMITS
from robotd.core.errors import UserError
from robotd.model.robot import Robot
from robotd.motion.compliance import Compliance
from robotd.motion.landing import Landing
from robotd.solver import Solution, SolverParams, State, Trajectory, Workspace, integrate, solve
from robotd.solver.consistency import signed_margin
from robotd.solver.kinematics import Kinematics
from robotd.solver.torques import ContactSplit, joint_torques
from robotd.solver.tracks import (
    ComTrack,
    ContactTrack,
    FrameOrientationTrack,
    FramePoseTrack,
    Gains,
    PostureTrack,
    Track,
    registry,
)

log = logging.getLogger("robotd.motion")


@dataclass
class Tick:
    t: float  # s, time of the state the solve started from
    q: np.ndarray  # after integration and clamp
    v: np.ndarray
    solution: Solution
    clamped: np.ndarray  # joints the clamp acted on
    torque: np.ndarray  # planned joint torques (joint order, N·m)
    goal: np.ndarray  # what the servos are sent: q + the servos' lead, clamped (joint order)


@dataclass(frozen=True)
class TargetChange:
    """A live target accepted by `Motion.set_target`: the track goes from `start` (where its
    target was at time `t`) to `to` in `duration` s, in the track's own coordinates."""

    track: str
    start: list[float]
    to: list[float]
    t: float  # s, choreography time the change starts at
    duration: float  # s

    def reply(self) -> dict:
        """The control socket's reply."""
        return {"ok": True, "track": self.track, "from": self.start, "to": self.to,
                "t": round(self.t, 4), "duration": self.duration}


def robot_size(robot: Robot) -> float:
    """A length the robot is measured by (m): the larger of its CoM height and the extent of its
    frames (the diagonal of their bounding box) at the start pose."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    pts = np.array([f.translation for f in data.oMf])
    extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) if len(pts) else 0.0
    com = pin.centerOfMass(robot.model, data, robot.q0)
    return max(extent, float(com[2]), 1e-3)


def _number(x: object) -> float | None:
    """x as a float when it is a real number (not a bool), else None."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        return None
    try:
        return float(x)
    except OverflowError:  # an integer too large for a float
        return math.inf


def _units(tr: Track) -> str:
    """What a track's values are, for messages (its kind's `units`)."""
    kind = registry.kind_of(tr)
    return kind.units if kind is not None else ""


def _components(tr: Track) -> list[str]:
    """What each of a track's values is (its kind's `components`; lengths for a track of a
    kind of its own)."""
    kind = registry.kind_of(tr)
    dim = tr.trajectory.dim
    return kind.component_list(dim) if kind is not None else ["m"] * dim


def base_frame(robot: Robot) -> int:
    """The body frame of the free-flyer's link (the pelvis or trunk)."""
    model = robot.model
    return next(i for i, f in enumerate(model.frames)
                if f.parentJoint == 1 and f.type == pin.FrameType.BODY)


def _independent(robot: Robot, tracks: list[Track], extra: Track) -> bool:
    """Whether `extra`'s rows add freedom to the track level of `tracks` at the start pose: in
    the null space of the contacts and the strict tracks, the rank of the track-level rows
    grows by `extra`'s row count. (A level head on a robot without a neck roll already fixes
    the trunk's roll; a lifted foot's pose does not.)"""
    kin = Kinematics(robot.model).update(robot.q0, np.zeros(robot.model.nv))
    strict = [kin.frame(c.frame_id)[0] for c in robot.contacts if c.active]
    strict += [t.compute_jacobian(kin) for t in tracks if t.priority == "high"]
    low = [t.compute_jacobian(kin) for t in tracks if t.priority == "low"]
    if not low:
        return True
    nv = robot.model.nv
    null = np.eye(nv)
    if strict:
        js = np.vstack(strict)
        null -= np.linalg.pinv(js) @ js
    a = np.vstack(low) @ null
    more = extra.compute_jacobian(kin) @ null
    b = np.vstack([a, more])
    tol = 1e-6 * max(1.0, float(np.abs(b).max()))
    return np.linalg.matrix_rank(b, tol) - np.linalg.matrix_rank(a, tol) == len(more)


def default_tracks(robot: Robot, tracks: list[Track]) -> list[Track]:
    """The balance tracks METHOD.md calls for, unless the choreography has its own: the horizontal
    CoM held where it starts (free-floating robots), the base link's orientation held where it
    starts (free-floating robots, weight `balance.base_weight`: otherwise the one part of the
    pose nothing holds, so a long reach folds the figure by turning its pelvis over, a sway
    rolls the trunk, and a spinning base races the hip joints to their speed limits; its roll
    only where that adds a freedom, `_independent`), and a posture level toward the start
    pose."""
    out = []
    c = robot.config.control
    kinds = {type(t) for t in tracks}
    posture_gains = Gains(c.gains.posture.kp, c.gains.posture.kd)
    if not robot.fixed_base and ComTrack not in kinds:
        out.append(ComTrack("balance_com", horizontal=True, weight=c.balance.com_weight,
                            gains=Gains(c.gains.com.kp, c.gains.com.kd)))
    base = None if robot.fixed_base or not c.balance.base_weight else base_frame(robot)
    if base is not None and not any(isinstance(t, FrameOrientationTrack | FramePoseTrack)
                                    and t.frame_id == base for t in tracks):
        # The roll only when nothing else fixes it: a head kept level on a robot without a neck
        # roll does, and two tracks on one freedom would leave the track level rank deficient.
        pitch_yaw = FrameOrientationTrack("base_level", base, weight=c.balance.base_weight,
                                          gains=posture_gains, axes=(1, 2))
        roll = FrameOrientationTrack("base_level", base, axes=(0,))
        out.append(FrameOrientationTrack("base_level", base, weight=c.balance.base_weight,
                                         gains=posture_gains)
                   if _independent(robot, tracks + out + [pitch_yaw], roll) else pitch_yaw)
    if not any(isinstance(t, PostureTrack) and t.priority == "posture" for t in tracks):
        ws_idx = [(j.idx_q, j.idx_v) for j in robot.joints]
        out.append(PostureTrack("posture", [i for i, _ in ws_idx], [i for _, i in ws_idx],
                                robot.model.nv, priority="posture",
                                weight=c.balance.posture_weight, gains=posture_gains))
    for track in out:
        track.balance = True  # the solver's fallback scales these back only last
    return out


class Motion:
    """Owns the state; `step()` advances one tick. `goal` is what the servos should be sent for
    the current state (at construction: for holding the initial pose still, so the start-up
    ramp ends where the first tick continues). `lead` continues the servos' lead of a motion
    this one replaces."""

    def __init__(self, robot: Robot, choreography: Choreography, params: SolverParams,
                 q: np.ndarray | None = None, v: np.ndarray | None = None,
                 lead: np.ndarray | None = None):
        self.robot = robot
        self.params = params
        self.ws = Workspace(robot)
        self.choreography = choreography
        self.q = (robot.q0 if q is None else q).copy()
        self.v = np.zeros(robot.model.nv) if v is None else v.copy()
        self.t = 0.0
        self._active: tuple[tuple[int, int], ...] = ()  # the joint-range rows of the last tick
        g = robot.config.control.gains.contact
        self._contact_gains = Gains(g.kp, g.kd)  # the solver's rows: at least 1/dt², 1/dt
        self.tracks = list(choreography.tracks)
        if choreography.balance:
            self.tracks += default_tracks(robot, self.tracks)
        kin = self.ws.kin.update(self.q, self.v)
        for track in self.tracks:
            track.bind(kin)
        self.contacts: dict[str, ContactTrack] = {
            c.name: ContactTrack.at_current_pose(c, kin, self._contact_gains)
            for c in robot.contacts if c.active}
        self._events = list(choreography.events)
        self._landings: dict[str, Landing] = {}  # contacts being settled onto the floor
        self.compliance = Compliance(robot, params.dt)
        self._split: tuple[tuple, ContactSplit] = ((), ContactSplit([]))
        if lead is not None:
            self.compliance.lead = lead.copy()
        else:
            a0 = np.zeros(robot.model.nv)
            tau = self._torques(list(self.contacts.values()), a0)
            self.compliance.settle(tau, self.v[self.ws.idx_v], a0[self.ws.idx_v])
        self.goal = self._goal(self.q)
        self._paused: list[tuple[Track, Trajectory]] | None = None
        self._size = robot_size(robot)  # m, what `set_target` measures position targets by
        self._stepped: SolverParams | None = None  # params for the last step longer than dt
        self._holding = False  # the last tick was held (`Solution.held`), and it was said

    @property
    def paused(self) -> bool:
        return self._paused is not None

    def pause(self) -> None:
        """Stop the choreography's clock: every track's target is held still where it is now
        (its velocity and acceleration zero), so the solver brings the body to rest there,
        balanced, instead of the servos stopping dead; contact events wait too."""
        if self._paused is None:
            self._paused = [(tr, tr.trajectory) for tr in self.tracks]
            for tr in self.tracks:
                tr.set_trajectory(Trajectory.constant(tr.trajectory.sample(self.t).value))

    def resume(self) -> None:
        """The tracks get their trajectories back and the clock goes on from where it stopped."""
        if self._paused is not None:
            for tr, trajectory in self._paused:
                tr.set_trajectory(trajectory)
            self._paused = None

    def set_target(self, track: str, value: Sequence[float], duration: float) -> TargetChange:
        """Move a track's target from where it is now to `value` over `duration` s (minimum-jerk,
        then held), in the track's own coordinates (offsets from the start when its values are
        relative). Refused with one line (UserError): an unknown track, a wrong count, a value
        that is not a finite number or is absurd for the track (`_check_target`), a duration
        outside (0, `LIMITS.target_seconds`], a paused choreography. Accepted targets the body
        cannot reach are fine: the solver makes the track give way (`Solution.gave_way`)."""
        names = [t.name for t in self.tracks]
        if track not in names:
            raise UserError(f"target: no track {track!r} (tracks: {', '.join(names)})")
        if self.paused:
            raise UserError("target: the choreography is paused: resume it first")
        tr = self.track(track)
        dim = tr.trajectory.dim
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
            raise UserError(f"target: track {track!r} takes a list of {dim} numbers "
                            f"(got {value!r:.60})")
        if len(value) != dim:
            raise UserError(f"target: track {track!r} takes {dim} numbers {_units(tr)}, "
                            f"got {len(value)}")
        numbers = [_number(x) for x in value]
        for k, x in enumerate(numbers):
            if x is None or not math.isfinite(x):
                raise UserError(f"target: {track}[{k}] = {value[k]!r:.40} is not a finite number")
        d = _number(duration)
        if d is None or not (math.isfinite(d) and 0 < d <= LIMITS.target_seconds):
            raise UserError(f"target: duration = {duration!r:.40} s; allowed: more than 0 and "
                            f"at most {LIMITS.target_seconds:g} s")
        t = self.t
        sample = tr.trajectory.sample(t)
        now = np.array(sample.value, dtype=float)
        to = np.array(numbers)
        self._check_target(tr, now, to)
        current = tr.trajectory
        if (current.end <= t + d and current.values.shape[0] >= 1
                and np.allclose(current.values[-1], to, rtol=0.0, atol=1e-9)):
            # the target it is already on its way to (a node that streams one pose): kept
            return TargetChange(track, now.tolist(), to.tolist(), t, max(current.end - t, 0.0))
        if sample.moving:  # a new target while one is in flight: on from its velocity
            tr.set_trajectory(Trajectory.continuing(t, sample, to, d))
        else:
            tr.set_trajectory(Trajectory(np.array([t, t + d]), np.vstack([now, to])))
        return TargetChange(track, now.tolist(), to.tolist(), t, d)

    def _check_target(self, tr: Track, now: np.ndarray, to: np.ndarray) -> None:
        """Physical sense per component of the track's kind (`TrackKind.components`): lengths
        (frames, the CoM) within `target_robot_sizes` robot sizes of where the target is now;
        angles within ±`target_angle`; a direction not all 0; joint angles inside their joints'
        configured ranges (absolute: origin + offset)."""
        comps = _components(tr)
        if "joint" in comps:
            self._check_joints(tr, to)
            return
        direction = [k for k, c in enumerate(comps) if c == "dir"]
        if direction:
            if not float(np.linalg.norm(to[direction])) > 1e-9:
                raise UserError(f"target: {tr.name} = {to.tolist()}; allowed: a direction, not "
                                "all 0")
            return
        self._check_reach(tr, now, to, comps)
        if tr.in_support and tr.priority == "high":
            self._check_com_support(tr, to)

    def _check_joints(self, tr: Track, to: np.ndarray) -> None:
        """Joint angles inside their joints' configured ranges (absolute: origin + offset)."""
        absolute = to + (tr.origin if tr.relative and tr.origin is not None else 0.0)
        by_q = {j.idx_q: j for j in self.robot.joints}
        for k, iq in enumerate(tr.idx_q.tolist()):
            j = by_q[iq]
            if not j.lower - 1e-9 <= absolute[k] <= j.upper + 1e-9:
                raise UserError(f"target: {tr.name}[{k}] puts {j.name} at {absolute[k]:.4g} rad;"
                                f" allowed: its range [{j.lower:g}, {j.upper:g}] rad")

    def _check_reach(self, tr: Track, now: np.ndarray, to: np.ndarray, comps: list[str]) -> None:
        """Lengths within `target_robot_sizes` robot sizes of where the target is now, angles
        within ±`target_angle`."""
        name = tr.name
        reach = LIMITS.target_robot_sizes * self._size
        angle = LIMITS.target_angle
        pos = [k for k, c in enumerate(comps) if c == "m"]
        if pos:
            dist = math.hypot(*(to[pos] - now[pos]).tolist())  # (no overflow on the way)
            if dist > reach:
                raise UserError(f"target: {name} = {to.tolist()} is {dist:.4g} m from where its "
                                f"target is now; allowed: within {reach:.3g} m "
                                f"({LIMITS.target_robot_sizes:g} robot sizes)")
        for k, c in enumerate(comps):
            if c == "rad" and abs(to[k]) > angle:
                raise UserError(f"target: {name}[{k}] = {to[k]:.4g} rad; allowed: within "
                                f"±{angle:.4g} rad")

    def _check_com_support(self, tr: Track, to: np.ndarray) -> None:
        """A `high` CoM track is met exactly: a target whose horizontal CoM is outside the
        support polygon of the active contacts, as they stand now, can never be physical."""
        if self.ws.free and self.contacts:
            kin = self.ws.kin.update(self.q, self.v)
            poly = self.ws.hull.polygon(kin.data, [c.contact for c in self.contacts.values()])
            xy = to[:2] + (tr.origin[:2] if tr.relative and tr.origin is not None else 0.0)
            margin = signed_margin(poly, xy)
            if margin < 0:
                raise UserError(f"target: {tr.name} = {to.tolist()} puts the CoM at "
                                f"({xy[0]:.3f}, {xy[1]:.3f}) m, {-1e3 * margin:.0f} mm outside "
                                f"the soles: a high-priority CoM target can never be met there;"
                                f" allowed: a CoM over the soles")

    def warm(self) -> None:
        """Do beside the loop what this motion's first tick would otherwise do inside it (the
        load thread calls this on a motion built to be swapped in): one solve at its own state,
        its result dropped, so the compiled core's model, mirrors and row stack exist. Nothing
        of the motion changes."""
        solve(self.ws, State(self.t, self.q, self.v, self._active), self.tracks,
              list(self.contacts.values()), self.params)

    def rebase(self, other: Motion) -> None:
        """Take over from `other`, the motion this one replaces (this one built from an older
        state, not stepped yet): its q, v, servo lead and joint-range warm start; the relative
        targets' origins and the contacts' anchors are taken where the body is now, so the first
        tick continues from there. Bounded work: one kinematics update, one bind per track and
        contact."""
        self.q = other.q.copy()
        self.v = other.v.copy()
        self.compliance.lead = other.compliance.lead.copy()
        kin = self.ws.kin.update(self.q, self.v)
        for track in self.tracks:
            track.bind(kin)
        contacts = {c.name: c for c in self.robot.contacts}
        self.contacts = {name: ContactTrack.at_current_pose(contacts[name], kin,
                                                            self._contact_gains)
                         for name in self.contacts}
        self._landings = {}
        self._active = other._active
        self.goal = self._goal(self.q)

    def recover(self) -> None:
        """Make the next ticks well-posed after the solver failed (the loop calls this before
        resuming from a solver fault): the body at rest where it is (the plan's velocities
        zeroed), every track's target held where its frame, CoM or joints are now, the contacts
        anchored where the soles are, the joint-range warm start cleared and a pause forgotten.
        The choreography's clock goes on; its remaining keyframes are dropped."""
        self.v = np.zeros(self.robot.model.nv)
        self._active = ()
        self._paused = None
        kin = self.ws.kin.update(self.q, self.v)
        for tr in self.tracks:
            tr.set_trajectory(Trajectory.constant(tr.value_now(kin)))
        self.contacts = {name: ContactTrack.at_current_pose(c.contact, kin, self._contact_gains)
                         for name, c in self.contacts.items()}
        self._landings = {}
        self._events = []

    def _torques(self, contacts: list[ContactTrack], a: np.ndarray) -> np.ndarray:
        key = tuple(map(id, contacts))
        if self._split[0] != key:
            self._split = (key, ContactSplit(contacts))
        return joint_torques(self.ws, self.q, self.v, a, self._split[1], self.params.solver)

    def _goal(self, q: np.ndarray) -> np.ndarray:
        goal = q[self.ws.idx_q] + self.compliance.lead
        np.minimum(goal, self.ws.upper, out=goal)
        np.maximum(goal, self.ws.lower, out=goal)
        return goal

    @property
    def names(self) -> list[str]:
        """Track names in record order: tracks, then every contact of the robot."""
        return [t.name for t in self.tracks] + [c.name for c in self.robot.contacts]

    def track(self, name: str) -> Track:
        return next(t for t in self.tracks if t.name == name)

    def _apply_events(self) -> None:
        while self._events and self._events[0].t <= self.t + 1e-12:
            ev = self._events.pop(0)
            contact = next(c for c in self.robot.contacts if c.name == ev.contact)
            if ev.active and ev.contact not in self.contacts:
                kin = self.ws.kin.update(self.q, self.v)
                track = ContactTrack.at_current_pose(contact, kin, self._contact_gains)
                self.contacts[ev.contact] = track
                landing = Landing.of(contact, track.reference, self.t,
                                     self.params.ground_z) if self.ws.free else None
                if landing is not None:
                    log.debug("%s: %s made %.1f mm off the floor: settled onto it in %.3f s",
                              self.choreography.name, ev.contact,
                              1e3 * (track.reference.translation[2] - self.params.ground_z),
                              landing.duration)
                    self._landings[ev.contact] = landing
            elif not ev.active:
                self.contacts.pop(ev.contact, None)
                self._landings.pop(ev.contact, None)

    def _settle(self, t: float) -> None:
        """The landing contacts' anchors where their soles are to be at `t`, the end of this
        tick (`Landing`); a landing on the floor is done."""
        for name, landing in list(self._landings.items()):
            self.contacts[name] = ContactTrack(landing.contact, landing.anchor(t),
                                               self._contact_gains)
            if landing.done(t):
                del self._landings[name]

    def _params_for(self, dt: float) -> SolverParams:
        """The solver's parameters for a step of `dt` (its braking rows count that step's
        travel); the period's own are `params`."""
        if abs(dt - self.params.dt) <= 1e-12 * self.params.dt:
            return self.params
        if self._stepped is None or self._stepped.dt != dt:
            self._stepped = dataclasses.replace(self.params, dt=dt)
        return self._stepped

    def step(self, dt: float | None = None) -> Tick:
        """One tick: solve at the current state, integrate over `dt` (default the period;
        after an overrun the daemon passes the time since the last tick, so the choreography
        keeps the clock's pace: the solver's step and the lead's rate limit use the same dt)."""
        if self._paused is None:
            self._apply_events()
        params = self._params_for(self.params.dt if dt is None else dt)
        dt = params.dt
        if self._landings and self._paused is None:
            self._settle(self.t + dt)
        contacts = list(self.contacts.values())
        sol = solve(self.ws, State(self.t, self.q, self.v, self._active), self.tracks, contacts,
                    params)
        self._active = sol.active
        t = self.t
        if sol.held:
            # Not integrated: the plan keeps its pose (the goals stay where they are) and comes
            # to rest, as the servos holding those goals do; said once until a tick integrates.
            if not self._holding:
                log.warning("%s: the plan holds its pose at t = %.3f s: %s",
                            self.choreography.name, t, sol.hold_reason)
            self._holding = True
            self.v = np.zeros_like(self.v)
            self._landings = {k: x.later(dt) for k, x in self._landings.items()}
            tau = self._torques(contacts, sol.a)
            clamped = np.zeros(len(self.ws.idx_q), dtype=bool)
        elif np.all(np.isfinite(sol.a)):
            if self._holding:
                log.info("%s: the plan moves again at t = %.3f s", self.choreography.name, t)
                self._holding = False
            tau = self._torques(contacts, sol.a)
            self.q, self.v, clamped = integrate(self.ws, self.q, self.v, sol.a, dt, contacts)
            self.compliance.update(tau, self.v[self.ws.idx_v], sol.a[self.ws.idx_v],
                                   dt / self.params.dt)
        else:
            tau = np.full(len(self.ws.idx_q), np.nan)
            clamped = np.zeros(len(self.ws.idx_q), dtype=bool)
        self.goal = self._goal(self.q)
        if self._paused is None:
            self.t += dt
        return Tick(t, self.q, self.v, sol, clamped, tau, self.goal)
