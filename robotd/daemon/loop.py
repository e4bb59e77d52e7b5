"""The loop kernel: the fixed-rate clock, the safety states, the bus I/O, integration and clamp,
and the tick; everything else is a part beside it (robotd.daemon.parts).

Each tick (absolute deadlines on the monotonic clock; sleep, then spin the last half
millisecond; missed ticks are skipped and counted, never bursted):
apply socket commands → solve + integrate + clamp (running) or step a ramp → collect the present
positions requested last tick → one sync write of all goals → send the next read request.

States: starting → ramping → running ⇄ paused / holding / teaching → faulted → stopping →
stopped. Faults are `robotd.daemon.faults`, the stop and the exit statuses
`robotd.daemon.stop`.

The loop thread does bounded work only: whatever may take long or block (reading and building a
loaded choreography, creating and writing a recording's files, status formatting) runs beside
it (`robotd.daemon.worker`), and its outcome comes back through the inbox, applied at a tick
boundary. Exit statuses (`EXIT_*`) tell the truth about how the robot was left.

Parts register through one interface (`robotd.daemon.part.Part`: their commands, and
hooks on a tick, a swap, a fault, the stop, the close and the snapshot); the kernel keeps a
named reference only to the parts whose single service it calls (the bring-up, teaching's
step, the recordings' losses, the progress of the choreography).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import logging
import queue
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from robotd.bus.base import Bus, BusError, Present
from robotd.choreography import Choreography
from robotd.core.bounds import LIMITS
from robotd.core.clock import Clock
from robotd.daemon.dispatch import PENDING, Command, CommandQueue, Handler, drain_inbox
from robotd.daemon.faults import REOPEN_EVERY, Faults
from robotd.daemon.notify import Notifier
from robotd.daemon.part import Hooks, Part
from robotd.daemon.parts.bringup import BringUp
from robotd.daemon.parts.loads import Loads
from robotd.daemon.parts.operator import Operator
from robotd.daemon.parts.progress import Progress
from robotd.daemon.parts.publishing import STATUS_PUBLISH, STREAM_PUBLISH, Publishing, SolutionView
from robotd.daemon.parts.recording import (
    ClientMcapWriter,
    ClientRecordingWriter,
    Recordings,
    client_writer,
)
from robotd.daemon.parts.teaching import Teaching
from robotd.daemon.parts.timed import TimedStarts
from robotd.daemon.plan import plan_buses
from robotd.daemon.ramp import Ramp, ramp_step
from robotd.daemon.readings import Readings
from robotd.daemon.silence import SilenceWatch
from robotd.daemon.stalls import Stalls
from robotd.daemon.stats import LoopStats
from robotd.daemon.stop import (
    EXIT_FAULTED,
    EXIT_INTERNAL,
    EXIT_NOT_SAVED,
    EXIT_OK,
    EXIT_START,
    EXIT_TORQUE_UNKNOWN,
    Stop,
)
from robotd.daemon.timed import Schedule, aligned_deadline
from robotd.daemon.worker import Background, ChoreographyLoader, Outcome
from robotd.model.robot import Robot
from robotd.motion.motion import Motion, Tick
from robotd.protocol.records import format_status
from robotd.solver import SolverParams

__all__ = ["EXIT_FAULTED", "EXIT_INTERNAL", "EXIT_NOT_SAVED", "EXIT_OK", "EXIT_START",
           "EXIT_TORQUE_UNKNOWN", "PENDING", "PARTS", "REOPEN_EVERY", "STATUS_PUBLISH",
           "STREAM_PUBLISH", "ClientMcapWriter", "ClientRecordingWriter", "Command", "Daemon",
           "Ramp", "SolutionView", "client_writer", "command_handlers"]

log = logging.getLogger("robotd.daemon")


def as_sent(tick: Tick, goals: np.ndarray, servo_k: list[int]) -> Tick:
    """The tick as the parts after the write see it (the recording): its goals as sent, the
    servos' (`servo_k`, in goal order) replaced by `goals` (after a part shaped them)."""
    sent = tick.goal.copy()
    sent[servo_k] = goals
    return dataclasses.replace(tick, goal=sent)

_P = TypeVar("_P", bound=Part)

# The loop runs with a short GIL switch interval: a worker thread (building a loaded motion,
# unpickling it) otherwise keeps the loop waiting up to 5 ms (the default) after each wake-up.
SWITCH_INTERVAL = 0.0005  # s
# A tick's one-by-one reads (after a group read came back incomplete) end this many periods after
# its deadline: the servos not reached are missing this tick, and the next tick starts on time.
READ_BUDGET = 0.75

# The parts, in registration order (the order their hooks run in).
PARTS: tuple[type[Part], ...] = (BringUp, Operator, Teaching, Recordings, Loads, Progress,
                                 TimedStarts, Publishing)


def command_handlers() -> dict[str, Callable[..., object]]:
    """Every command the loop answers, with its handler function (unbound: `Part.cmd_<name>`)."""
    return {name: getattr(part, f"cmd_{name}") for part in PARTS for name in part.HANDLES}


class Daemon:
    """The loop kernel of one robot (see the module's docstring)."""

    def __init__(self, robot: Robot, bus: Bus, choreography: Choreography,
                 rate_hz: float | None = None, duration: float | None = None,
                 notifier: Notifier | None = None, clock: Clock | None = None,
                 consistency: bool = True, choreography_dir: str | Path | None = None,
                 recording_dir: str | Path | None = None):
        self.robot = robot
        self.cfg = robot.config.control
        self.bus = bus
        self.clock = clock or Clock()
        self.params = SolverParams.from_robot(robot, rate_hz, consistency=consistency)
        self.period = self.params.dt
        self.duration = duration
        self.notifier = notifier or Notifier()
        self.choreography = choreography
        self.motion: Motion | None = None
        self.state = "starting"
        self.reason = ""
        self._servos(robot, bus)
        self.stats = LoopStats(self.period)
        self.stalls = Stalls(self.stats, self.period)  # counts, logs, loop time
        self.stream_wanted = False  # a state-stream subscriber is connected (the server says)
        # the network's publisher asks for snapshots at least this often [s] (None: no publisher)
        self.snapshot_every: float | None = None
        self.deadline = 0.0  # the clock time the current tick was due at
        self.started_at: float | None = None  # clock time the motion first started
        self.loop_started: float | None = None  # clock time of the loop's first tick
        self.bus_plan: list = []  # BusTiming per bus (`plan_buses`, at start-up)
        self.schedule = Schedule(self.period, LIMITS.timed_ahead_seconds)  # a timed command
        # Files a client names stay inside these (robotd.daemon.paths).
        self.choreography_dir = Path(choreography_dir or self.cfg.files.choreographies)
        self.recording_dir = Path(recording_dir or self.cfg.files.recordings)
        # Work beside the loop; outcomes come back through the inbox (run at tick boundaries).
        self.inbox: queue.SimpleQueue[tuple[Callable[[Outcome], None], Outcome]] = \
            queue.SimpleQueue()
        self.io = Background("robotd-io", self.inbox, LIMITS.recording_chunks_waiting + 4)
        self.loads = Background("robotd-load", self.inbox, 2)
        self.loader = ChoreographyLoader(robot, LIMITS.load_seconds, LIMITS.load_memory_bytes)
        self.commands = CommandQueue(LIMITS.command_queue)
        self.exit = False
        self.ready_sent = False
        self._tick_index = 0
        self._snapshot: dict = {"state": self.state}  # the socket thread reads it …
        self._status_lock = threading.Lock()  # … under this lock
        # Called after each motion tick with (tick, q, v at the start of the tick).
        self.tick_observers: list[Callable[[object, np.ndarray, np.ndarray], None]] = []
        self.faults = Faults(self)
        self.stop = Stop(self)
        self.parts: list[Part] = []
        self.handlers: dict[str, Handler] = {}
        for part in PARTS:
            self.register(part(self))
        self.bringup = self._part(BringUp)
        self.teaching = self._part(Teaching)
        self.recordings = self._part(Recordings)
        self.progress = self._part(Progress)
        self.publishing = self._part(Publishing)

    def _servos(self, robot: Robot, bus: Bus) -> None:
        """The servo joints, their ranges and goals, the bus's keys and what is read of them; what
        the last motion tick planned."""
        self.joints = [j for j in robot.joints if j.servo is not None]
        self.idx_q = np.array([j.idx_q for j in self.joints], dtype=int)
        self.idx_v = np.array([j.idx_v for j in self.joints], dtype=int)
        self.servo_k = [k for k, j in enumerate(robot.joints) if j.servo is not None]
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self.goals = np.clip(robot.q0[self.idx_q], self.lower, self.upper)
        self.ramp_limit = np.array([j.max_velocity for j in self.joints])
        self.ramp: Ramp | None = None
        self.goals_valid = False  # no goal written yet
        self.present: Present | None = None
        # the bus's key of each servo, in joints order: its id, or bus index × 256 + id where
        # the same id is on two buses (`MultiBus.ids`)
        self.servo_keys = list(getattr(bus, "ids", [j.id for j in self.joints]))
        self.last_seen = dict.fromkeys(self.servo_keys, 0.0)  # clock time of the last answer
        # silence judged from the reads made, on loop time (robotd.daemon.silence); each
        # servo's last good reading for the status, the stream and joint_states
        self.silence = SilenceWatch(self.servo_keys, self.cfg.fault.reply_window,
                                    LIMITS.bus_reads_per_window)
        self.readings = Readings(self.servo_keys)
        self.read_pending = False
        self.bus_open = False
        self.torque_on = False
        self.solution = None
        self.torques = np.full(len(self.joints), np.nan)  # planned, last motion tick
        self.planned = np.full(len(self.joints), np.nan)  # planned angles, last motion tick
        self.q_before = robot.q0.copy()  # q and v at the start of the last motion tick
        self.v_before = np.zeros(robot.model.nv)
        self.corrected = 0
        self.invalid = 0

    def register(self, part: Part) -> None:
        """Add a part: its commands and its hooks (after those registered before it). Before
        the loop starts (the parts of PARTS, then optional ones such as the leader)."""
        self.parts.append(part)
        self.handlers.update(part.commands())
        self.hooks = Hooks(self.parts)

    def _part(self, kind: type[_P]) -> _P:
        """The registered part of type `kind` (the few whose one service the kernel calls)."""
        (part,) = (p for p in self.parts if type(p) is kind)
        return part

    # --- outside the loop -------------------------------------------------------------------
    def request_stop(self, why: str = "") -> None:
        """From any thread or a signal handler (async-signal safe: no lock, no log): the loop
        begins the stop at its next tick and logs `why` there; a second request while stopping
        is logged and changes nothing."""
        self.stop.request(why)

    def post(self, name: str, args: dict, on_done: Callable[[dict], None]) -> None:
        """From any thread, never blocking: run a command at a tick boundary; `on_done(reply)`
        is called once (from the loop thread, or at once when the queue is full)."""
        self.commands.post(name, args, on_done)

    def submit(self, name: str, args: dict, timeout: float = 5.0) -> dict:
        """Blocking form of `post` (tests, tools): the reply, or an error after `timeout`."""
        return self.commands.submit(name, args, timeout)

    def status(self) -> dict:
        """The status object (socket thread): state, loop and solver figures, ZMP, servos, from
        the last snapshot the loop published (it replaces the snapshot, never mutates it)."""
        return format_status(self._snapshot, self.joints, self.clock.now())

    # --- start-up and run -------------------------------------------------------------------
    def run(self) -> int:
        """Plan the buses, bring the robot up, run the loop until the stop; the exit status."""
        code = self._start()
        if code is not None:
            return code
        gc.disable()
        switch = sys.getswitchinterval()
        sys.setswitchinterval(min(switch, SWITCH_INTERVAL))
        try:
            self._loop()
        except Exception:  # noqa: BLE001 - logged once with its traceback; then a safe stop
            log.exception("internal error in the loop")
            self.stop.internal_error = True
            self.stop.emergency()
        finally:
            sys.setswitchinterval(switch)
            gc.enable()
            self._shutdown_bus()
        for hook in self.hooks.on_close:  # a recording's finish completes
            hook()
        return self.stop.exit_status(self.recordings.lost)

    def _start(self) -> int | None:
        """Up to the start-up ramp armed: None, or EXIT_START (logged) when it failed."""
        try:
            self.bus_plan = plan_buses(self.bus, self.period, self.cfg)
        except BusError as exc:
            for line in exc.lines:
                log.error("%s", line)
            return EXIT_START
        # The motion is built before the start-up ramp, which ends at its first goals (the
        # initial pose, with the lead that holds it still), and the start-up objects are frozen
        # out of the collector before the loop's first tick.
        self.motion = Motion(self.robot, self.choreography, self.params)
        if not self.clock.virtual:  # before torque-on: later it would compete with the loop
            try:
                self.loader.warm()
            except OSError as exc:
                log.warning("the loader process did not start (%s): loads will try again", exc)
        gc.collect()
        gc.freeze()
        try:
            self.bringup.bring_up(self.motion.goal[self.servo_k], self.start_motion,
                                  "start-up")
        except BusError as exc:
            for line in exc.lines:
                log.error("%s", line)
            self._shutdown_bus()
            return EXIT_START
        return None

    def start_motion(self) -> None:
        """The start-up ramp arrived: the choreography runs (READY=1 the first time)."""
        self.state = "running"
        if self.started_at is None:
            self.started_at = self.clock.now()
        self.progress.started()
        if not self.ready_sent:
            self.notifier.ready(self.publishing.status_line())
            self.ready_sent = True
            log.info("running %s at %g Hz", self.choreography.name, 1 / self.period)

    def resume_motion(self) -> None:
        """Continue the choreography: from rest at the held pose after a hold or a fault (the
        servos were stopped there), as it is after a pause (the solver brought it to rest)."""
        assert self.motion is not None
        if self.state != "paused":
            self.motion.v[:] = 0.0
        self.motion.resume()
        self.state = "running"
        log.info("resumed")

    def _shutdown_bus(self) -> None:
        with contextlib.suppress(BusError):  # idempotent: a bus of several may be half open
            self.bus.close()
        self.bus_open = False

    # --- the loop ---------------------------------------------------------------------------
    def _loop(self) -> None:
        clock = self.clock
        next_deadline = self.loop_started = clock.now()
        dt = self.period  # the time this tick stands for: its period, and the skipped ones'
        while not self.exit:
            clock.wait_until(next_deadline)
            start = clock.now()
            work_start, cpu_start = time.perf_counter(), time.thread_time()
            self.stats.jitter.add(start - next_deadline)
            self.stats.starts.add(start)
            self.stats.ticks += 1
            self.stats.phases.clear()
            self.deadline = next_deadline
            try:
                self._tick(start, dt)
            except Exception:  # noqa: BLE001 - a bug never leaves the robot without a stop
                if self.state in ("stopping", "stopped"):
                    raise  # the stop itself failed: run() turns torque off at once
                log.exception("internal error in a tick; stopping")
                self.stop.internal_error = True
                self.request_stop()
            work = time.perf_counter() - work_start
            cpu = time.thread_time() - cpu_start
            self.stats.work.add(work)
            self.stats.cpu.add(cpu)
            next_deadline += self.period
            end = clock.now()
            late = end - next_deadline
            dt = self.period
            if late > 0:  # a stall: skip the ticks missed, never burst to catch up; the next
                skipped = int(late // self.period) + 1  # tick steps the motion by their time
                next_deadline += skipped * self.period
                dt = self.stalls.overran(end, skipped, start - self.deadline, work, cpu,
                                         end - start - work)
            if self.schedule.rephase_to is not None:  # a timed command: a deadline on its `at`
                next_deadline = aligned_deadline(next_deadline, self.schedule.rephase_to,
                                                 self.period)
                self.schedule.rephase_to = None
            if self._tick_index % 200 == 0:
                gc.collect(0)

    def loop_now(self) -> float:
        """Loop time of this tick: its deadline less the time of the ticks stalls kept from
        being made (`Stalls`), so each tick made advances it by one period and nothing else
        does. The ramps' deadlines and the servos' silence are measured on it."""
        return self.stalls.loop_time(self.deadline)

    def _tick(self, now: float, dt: float) -> None:
        """Outcomes of work done beside the loop, commands, the state's step (the solve, then
        one Sync Write), the answer to the read sent last tick, the next read; then the parts'
        end of the tick (a timed load readied, the snapshot published)."""
        self._tick_index += 1
        self.bus.read_budget(self.deadline + READ_BUDGET * self.period - now)
        drain_inbox(self.inbox, LIMITS.commands_per_tick)
        self.commands.apply(self.handlers, LIMITS.commands_per_tick, self.faults.bus_error)
        if self.stop.requested.is_set():
            self.stop.log_reasons()
            if self.state not in ("stopping", "stopped"):
                self.stop.begin()
        for before in self.hooks.before_step:  # a timed command begins on its tick
            dt = before(dt)
        try:
            self._step(now, dt)
        except BusError as exc:
            self.faults.bus_error(exc)
        self._bus_io()
        for after in self.hooks.after_tick:
            after(now)
        self.bus.read_budget(None)

    def _bus_io(self) -> None:
        """The answer to the read sent last tick, collected only after the solve, so it has a
        whole tick to arrive instead of stalling the write (the bus collects it first itself
        when anything is sent before); then the next read request."""
        if self.read_pending and self.bus_open:
            self.read_pending = False
            t0 = time.perf_counter()
            try:
                self.faults.take_present(self.bus.collect_present())
            except BusError as exc:
                self.faults.bus_error(exc)
            self.stats.add("collect", time.perf_counter() - t0)
        try:
            if self.bus_open and self.state not in ("faulted", "stopped") and (
                    self._tick_index % self.cfg.read_every == 0):
                t0 = time.perf_counter()
                self.bus.request_present()
                self.stats.add("request", time.perf_counter() - t0)
                self.read_pending = True
        except BusError as exc:
            self.faults.bus_error(exc)

    def _step(self, now: float, dt: float) -> None:
        state = self.state
        if state == "ramping" or (state == "stopping" and self.ramp is not None):
            ramp_step(self, dt)
        elif state in ("running", "paused"):
            self._run_step(dt)  # paused: the solver keeps the body balanced, its clock stopped
        elif state == "holding":
            self.write(self.goals)
        elif state == "teaching":
            self.teaching.step()
        elif state == "faulted":
            self.faults.faulted_step(now)
        elif state == "stopping":
            self.stop.finish()
        self.faults.check_servos()

    def _run_step(self, dt: float) -> None:
        """One solve and integration over `dt` (the period, or after an overrun the time since
        the last tick: the choreography advances with the clock, never slower)."""
        motion = self.motion
        assert motion is not None
        t0 = time.perf_counter()
        try:
            tick = motion.step(dt)
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
            self.faults.solver_failed = True
            self.fault(f"the solver failed ({type(exc).__name__}: {exc}); the last valid "
                       "goals are held")
            return
        self.stats.add("solver", time.perf_counter() - t0)
        sol = tick.solution
        self.solution = sol
        self.corrected += sol.corrected
        self.invalid += not sol.valid
        if self.faults.held_too_long(sol, dt):
            return
        goals = tick.goal[self.servo_k]
        for shape in self.hooks.shape_goals:  # the leader's joints (leader–follower)
            goals = shape(goals)
            tick = as_sent(tick, goals, self.servo_k)
        self.torques = tick.torque[self.servo_k]
        self.planned = tick.q[self.idx_q]
        if not (np.all(np.isfinite(sol.a)) and np.all(np.isfinite(goals))):
            self.faults.solver_failed = True
            self.fault("the solver returned a non-finite result; the last valid goals are held")
            return
        self.write(goals)
        for hook in self.hooks.on_motion_tick:  # the recording's row, the choreography's end
            hook(tick)
        for observe in self.tick_observers:
            observe(tick, self.q_before, self.v_before)
        self.q_before, self.v_before = motion.q.copy(), motion.v.copy()
        if self.duration is not None and motion.t >= self.duration - 1e-6 * self.period:
            log.info("duration of %g s reached", self.duration)
            self.request_stop()

    def write(self, goals: np.ndarray) -> None:
        """The only place goals reach the bus: finite and inside the ranges, or not at all."""
        if not self.bus_open:
            return
        if not np.all(np.isfinite(goals)):
            self.fault("non-finite goal refused; the last valid goals are held")
            return
        goals = np.clip(goals, self.lower, self.upper)
        t0 = time.perf_counter()
        self.bus.write_goals(goals)
        self.stats.add("write", time.perf_counter() - t0)
        self.goals = goals
        self.goals_valid = True

    # --- the interface of the parts (robotd.daemon.part.Kernel) -------------------------
    def fault(self, reason: str) -> None:
        """Fault the robot (`robotd.daemon.faults`)."""
        self.faults.fault(reason)

    def interrupted(self) -> None:
        """A pause, hold, teach or fault: the choreography's end line says so."""
        self.progress.interrupted()

    def end_teaching(self, why: str) -> None:
        """Hold or resume while teaching: torque back on at the taught pose (UserError when a
        freed joint is outside its range)."""
        self.teaching.end(why)

    def apply(self, name: str) -> object:
        """Run the handler of command `name` without arguments (a timed pause or resume)."""
        return self.handlers[name]()

    def swap(self, new: Motion, rebased: bool = False) -> None:
        """The new motion takes over from the current state (bounded work: `Motion.rebase`;
        `rebased`: it already did, at the end of the last tick)."""
        old = self.motion
        assert old is not None
        if not rebased:
            new.rebase(old)
        if old.paused:
            new.pause()
        self.motion = new
        self.choreography = new.choreography
        self.q_before, self.v_before = new.q.copy(), new.v.copy()
        for hook in self.hooks.on_swap:  # the recording stops, the progress begins anew
            hook(new)

