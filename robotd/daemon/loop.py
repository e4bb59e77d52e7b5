"""The loop room: the fixed-rate clock, start-up and stop, faults, and streaming goals.

Each tick (absolute deadlines on the monotonic clock; sleep, then spin the last half
millisecond; missed ticks are skipped and counted, never bursted):
apply socket commands → solve + integrate + clamp (running) or step a ramp → collect the present
positions requested last tick → one sync write of all goals → send the next read request.

States: starting → ramping → running ⇄ paused / holding → faulted → stopping → stopped.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robotd.bus.base import Bus, BusError, BusGone, Present
from robotd.choreography import Choreography, load_choreography
from robotd.daemon.clock import Clock
from robotd.daemon.notify import Notifier
from robotd.daemon.stats import LoopStats
from robotd.errors import UserError
from robotd.generate import Recorder
from robotd.limits import LIMITS
from robotd.model.robot import Robot
from robotd.motion import Motion
from robotd.solver import SolverParams, Trajectory

log = logging.getLogger("robotd.daemon")

REOPEN_EVERY = 1.0  # s between attempts to reopen a vanished bus


@dataclass
class Command:
    """A request handed to the loop. The loop calls `finish` once, from the loop thread, with the
    reply; `on_done` (if any) must be cheap and never block (the socket server only queues the
    reply and wakes its selector)."""

    name: str
    args: dict
    on_done: Callable[[dict], None] | None = None
    done: threading.Event = field(default_factory=threading.Event)
    reply: dict | None = None

    def finish(self, reply: dict) -> None:
        self.reply = reply
        self.done.set()
        if self.on_done is not None:
            self.on_done(reply)


@dataclass
class Ramp:
    target: np.ndarray  # rad per joint
    then: Callable[[], None]
    deadline: float  # monotonic; a ramp that takes longer faults
    what: str


class Daemon:
    def __init__(self, robot: Robot, bus: Bus, choreography: Choreography,
                 rate_hz: float | None = None, duration: float | None = None,
                 notifier: Notifier | None = None, clock: Clock | None = None,
                 consistency: bool = True):
        self.robot = robot
        self.cfg = robot.config.control
        self.bus = bus
        self.clock = clock or Clock()
        self.params = SolverParams.from_robot(robot, rate_hz, consistency=consistency)
        self.period = self.params.dt
        self.duration = duration
        self.notifier = notifier or Notifier()
        self.joints = [j for j in robot.joints if j.servo is not None]
        self.idx_q = np.array([j.idx_q for j in self.joints], dtype=int)
        self._servo_k = [k for k, j in enumerate(robot.joints) if j.servo is not None]
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self.choreography = choreography
        self.motion: Motion | None = None
        self.state = "starting"
        self.reason = ""
        self.goals = np.clip(robot.q0[self.idx_q], self.lower, self.upper)
        self.goals_valid = False  # no goal written yet
        self.present: Present | None = None
        self.last_seen = {j.id: 0.0 for j in self.joints}
        self.read_pending = False
        self.bus_open = False
        self.torque_on = False
        self.ramp: Ramp | None = None
        self.commands: queue.Queue[Command] = queue.Queue(LIMITS.command_queue)
        self.stats = LoopStats(self.period)
        self.recorder: Recorder | None = None
        self.record_path: str | None = None
        self.solution = None
        self.torques = np.full(len(self.joints), np.nan)  # planned, last motion tick
        self.planned = np.full(len(self.joints), np.nan)  # planned angles, last motion tick
        self._rec_q = robot.q0.copy()
        self._rec_v = np.zeros(robot.model.nv)
        self.corrected = 0
        self.invalid = 0
        self._stop_requested = threading.Event()
        self._exit = False
        self._next_reopen = 0.0
        self._ready_sent = False
        self._last_watchdog = 0.0
        self._last_status = 0.0
        self._tick_index = 0
        self._snapshot: dict = {"state": self.state}
        self._status_lock = threading.Lock()
        self.exit_code = 0
        # Called after each motion tick with (tick, q, v at the start of the tick).
        self.tick_observers: list[Callable[[object, np.ndarray, np.ndarray], None]] = []

    # --- outside the loop -------------------------------------------------------------------
    def request_stop(self) -> None:
        self._stop_requested.set()

    def post(self, name: str, args: dict, on_done: Callable[[dict], None]) -> None:
        """From any thread, never blocking: run a command at a tick boundary; `on_done(reply)`
        is called once (from the loop thread, or at once when the queue is full)."""
        cmd = Command(name, args, on_done)
        try:
            self.commands.put_nowait(cmd)
        except queue.Full:
            cmd.finish({"ok": False, "error": "busy: too many commands waiting for the loop "
                                              "(try again)"})

    def submit(self, name: str, args: dict, timeout: float = 5.0) -> dict:
        """Blocking form of `post` (tests, tools): the reply, or an error after `timeout`."""
        cmd = Command(name, args)
        try:
            self.commands.put_nowait(cmd)
        except queue.Full:
            return {"ok": False, "error": "busy: too many commands waiting for the loop"}
        if not cmd.done.wait(timeout):
            return {"ok": False, "error": "the loop did not answer in time"}
        return cmd.reply or {"ok": True}

    # --- start-up ---------------------------------------------------------------------------
    def _bring_up(self, then_target: np.ndarray, then: Callable[[], None], what: str) -> None:
        """Open (exclusive), ping and check models, configure, read present, write goal =
        present, torque on, then ramp at bounded joint speed to `then_target`."""
        self.state = "starting"
        if not self.bus_open:
            self.bus.open()
            self.bus_open = True
        self.bus.ping_all()
        self.bus.configure(self.cfg.fault.bus_watchdog)
        present = None
        for _ in range(5):
            present = self.bus.read_present()
            if present.complete:
                break
        if present is None or not present.complete:
            raise BusError(f"no present position from servo(s) "
                           f"{', '.join(map(str, present.missing if present else []))}")
        self._take_present(present)
        start = np.clip(present.positions, self.lower, self.upper)
        outside = np.flatnonzero(np.abs(start - present.positions) > 1e-3)
        for k in outside:
            log.warning("%s starts at %.3f rad, outside its range [%g, %g]: its first goal is "
                        "the nearest bound", self.joints[k].name, present.positions[k],
                        self.lower[k], self.upper[k])
        self._write(start)  # goal = present before torque-on: no jump toward a stale goal
        self.bus.torque(True)
        self.torque_on = True
        self.state = "ramping"
        distance = float(np.max(np.abs(then_target - start), initial=0.0))
        log.info("%s: ramp of %.3f rad at %.2f rad/s", what, distance,
                 self.cfg.start.ramp_velocity)
        self.ramp = Ramp(np.clip(then_target, self.lower, self.upper), then,
                         self.clock.now() + self.cfg.start.ramp_timeout, what)

    def _start_motion(self) -> None:
        self.state = "running"
        if not self._ready_sent:
            self.notifier.ready(self._status_line())
            self._ready_sent = True
            log.info("running %s at %g Hz", self.choreography.name, 1 / self.period)

    def _resume_motion(self) -> None:
        """Continue the choreography: from rest at the held pose after a hold or a fault (the
        servos were stopped there), as it is after a pause (the solver brought it to rest)."""
        assert self.motion is not None
        if self.state != "paused":
            self.motion.v[:] = 0.0
        self.motion.resume()
        self.state = "running"
        log.info("resumed")

    # --- the loop ---------------------------------------------------------------------------
    def _motion_goals(self) -> np.ndarray:
        """The goals of the motion's current state (the servos' lead included)."""
        assert self.motion is not None
        return self.motion.goal[self._servo_k]

    def run(self) -> int:
        # The motion is built before the start-up ramp, which ends at its first goals (the
        # initial pose, with the lead that holds it still), and the start-up objects are frozen
        # out of the collector before the loop's first tick.
        self.motion = Motion(self.robot, self.choreography, self.params)
        gc.collect()
        gc.freeze()
        try:
            self._bring_up(self._motion_goals(), self._start_motion, "start-up")
        except BusError as exc:
            for line in exc.lines:
                log.error("%s", line)
            self._shutdown_bus()
            return 2
        gc.disable()
        clock = self.clock
        next_deadline = clock.now()
        try:
            while not self._exit:
                clock.wait_until(next_deadline)
                start = clock.now()
                work_start = time.perf_counter()
                self.stats.jitter.add(start - next_deadline)
                self.stats.starts.add(start)
                self.stats.ticks += 1
                self._tick(start)
                self.stats.work.add(time.perf_counter() - work_start)
                next_deadline += self.period
                late = clock.now() - next_deadline
                if late > 0:  # a whole tick missed: skip ahead, never burst to catch up
                    skipped = int(late // self.period) + 1
                    self.stats.overruns += skipped
                    next_deadline += skipped * self.period
                if self._tick_index % 200 == 0:
                    gc.collect(0)
        finally:
            gc.enable()
            self._shutdown_bus()
        return self.exit_code

    def _tick(self, now: float) -> None:
        """Commands, the state's step (the solve, then one Sync Write), the answer to the read
        sent last tick, the next read. The answer is collected only after the solve, so it has
        a whole tick to arrive instead of stalling the write (the bus collects it first itself
        when anything is sent before)."""
        self._tick_index += 1
        self._commands()
        if self._stop_requested.is_set() and self.state not in ("stopping", "stopped"):
            self._begin_stop()
        try:
            self._step(now)
        except BusError as exc:
            self._bus_error(exc)
        if self.read_pending and self.bus_open:
            self.read_pending = False
            t0 = time.perf_counter()
            try:
                self._take_present(self.bus.collect_present())
            except BusError as exc:
                self._bus_error(exc)
            self.stats.collect.add(time.perf_counter() - t0)
        try:
            if self.bus_open and self.state not in ("faulted", "stopped") and (
                    self._tick_index % self.cfg.read_every == 0):
                t0 = time.perf_counter()
                self.bus.request_present()
                self.stats.request.add(time.perf_counter() - t0)
                self.read_pending = True
        except BusError as exc:
            self._bus_error(exc)
        self._publish(now)

    def _step(self, now: float) -> None:
        state = self.state
        if state == "ramping" or (state == "stopping" and self.ramp is not None):
            self._ramp_step(now)
        elif state in ("running", "paused"):
            self._run_step()  # paused: the solver keeps the body balanced, its clock stopped
        elif state == "holding":
            self._write(self.goals)
        elif state == "faulted":
            self._faulted_step(now)
        elif state == "stopping":
            self._finish_stop()
        self._check_servos(now)

    def _ramp_step(self, now: float) -> None:
        ramp = self.ramp
        assert ramp is not None
        step = self.cfg.start.ramp_velocity * self.period
        goals = self.goals + np.clip(ramp.target - self.goals, -step, step)
        self._write(goals)
        if np.allclose(goals, ramp.target, atol=1e-9):
            self.ramp = None
            ramp.then()
        elif now > ramp.deadline:
            self.ramp = None
            self._fault(f"{ramp.what} ramp did not finish within "
                        f"{self.cfg.start.ramp_timeout:g} s")

    def _run_step(self) -> None:
        motion = self.motion
        assert motion is not None
        t0 = time.perf_counter()
        try:
            tick = motion.step()
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
            self._fault(f"the solver failed ({type(exc).__name__}: {exc}); the last valid "
                        "goals are held")
            return
        self.stats.solver.add(time.perf_counter() - t0)
        sol = tick.solution
        self.solution = sol
        self.corrected += sol.corrected
        self.invalid += not sol.valid
        goals = tick.goal[self._servo_k]
        self.torques = tick.torque[self._servo_k]
        self.planned = tick.q[self.idx_q]
        if not (np.all(np.isfinite(sol.a)) and np.all(np.isfinite(goals))):
            self._fault("the solver returned a non-finite result; the last valid goals are held")
            return
        self._write(goals)
        if self.recorder is not None:
            self.recorder.add(tick.t, self._rec_q, self._rec_v, tick)
        for observe in self.tick_observers:
            observe(tick, self._rec_q, self._rec_v)
        self._rec_q, self._rec_v = motion.q.copy(), motion.v.copy()
        if self.duration is not None and motion.t >= self.duration - 1e-6 * self.period:
            log.info("duration of %g s reached", self.duration)
            self.request_stop()

    def _write(self, goals: np.ndarray) -> None:
        """The only place goals reach the bus: finite and inside the ranges, or not at all."""
        if not self.bus_open:
            return
        if not np.all(np.isfinite(goals)):
            self._fault("non-finite goal refused; the last valid goals are held")
            return
        goals = np.clip(goals, self.lower, self.upper)
        t0 = time.perf_counter()
        self.bus.write_goals(goals)
        self.stats.write.add(time.perf_counter() - t0)
        self.goals = goals
        self.goals_valid = True

    # --- faults -----------------------------------------------------------------------------
    def _take_present(self, present: Present) -> None:
        self.present = present
        for dxl_id in present.servos:
            self.last_seen[dxl_id] = present.t
        for dxl_id in present.alerts:
            if self.state not in ("faulted", "starting"):
                errors = self.bus.hardware_error(dxl_id)
                name = self._joint_name(dxl_id)
                self._fault(f"servo {dxl_id} ({name}) hardware error: "
                            f"{', '.join(errors) or 'alert'}")

    def _check_servos(self, now: float) -> None:
        if self.state not in ("running", "paused", "holding", "ramping"):
            return
        window = self.cfg.fault.reply_window
        silent = [i for i, t in self.last_seen.items() if t and now - t > window]
        if silent:
            names = ", ".join(f"{i} ({self._joint_name(i)})" for i in silent)
            self._fault(f"no reply from servo {names} for more than {1e3 * window:.0f} ms")

    def _joint_name(self, dxl_id: int) -> str:
        return next((j.name for j in self.joints if j.id == dxl_id), "?")

    def _fault(self, reason: str) -> None:
        if self.state == "faulted":
            return
        log.error("fault: %s", reason)
        self.state = "faulted"
        self.reason = reason
        self.ramp = None
        if self.cfg.fault.action == "torque_off" and self.bus_open:
            try:
                self.bus.torque(False)
                self.torque_on = False
            except BusError as exc:
                log.error("%s", exc)

    def _bus_error(self, exc: BusError) -> None:
        if isinstance(exc, BusGone):
            if self.bus_open:
                self.bus.close()
            self.bus_open = False
            self.read_pending = False
            self._fault(f"bus gone: {exc}; reopening every {REOPEN_EVERY:g} s")
            self._next_reopen = self.clock.now() + REOPEN_EVERY
        else:
            self._fault(str(exc))

    def _faulted_step(self, now: float) -> None:
        if not self.bus_open:
            if now >= self._next_reopen:
                self._next_reopen = now + REOPEN_EVERY
                try:
                    self._recover("bus back")
                except BusError as exc:
                    if self.bus_open:
                        self.bus.close()
                        self.bus_open = False
                    log.debug("reopen failed: %s", exc)
                    self.state = "faulted"
            return
        if self.cfg.fault.action == "hold" and self.goals_valid and self.torque_on:
            self._write(self.goals)

    def _recover(self, why: str) -> None:
        """Back through the start-up sequence and ramp to the pose the motion holds."""
        target = self.goals.copy()
        # READY=1 went out when the motion first started: from then on it is resumed.
        then = self._resume_motion if self._ready_sent else self._start_motion
        self._bring_up(target, then, why)
        self.reason = ""
        for k in self.last_seen:
            self.last_seen[k] = 0.0
        log.info("%s: recovering through the start-up ramp", why)

    # --- stop -------------------------------------------------------------------------------
    def _begin_stop(self) -> None:
        log.info("stopping (%s)", self.cfg.stop.action)
        self.notifier.stopping()
        previous = self.state
        self.state = "stopping"
        self._stop_deadline = self.clock.now() + self.cfg.stop.timeout
        if self.recorder is not None:
            self._record_stop()
        if self.cfg.stop.action == "rest" and previous not in ("faulted",) and self.bus_open \
                and self.torque_on:
            rest = self.robot.q0[self.idx_q].copy()
            for name, angle in (self.cfg.stop.rest_posture or {}).items():
                rest[[j.name for j in self.joints].index(name)] = angle
            self.ramp = Ramp(np.clip(rest, self.lower, self.upper), self._finish_stop,
                             self._stop_deadline, "stop")
        else:
            self.ramp = None

    def _finish_stop(self) -> None:
        self.ramp = None
        if self.bus_open:
            try:
                if self.cfg.stop.torque == "off":
                    self.bus.torque(False)
                    self.torque_on = False
            except BusError as exc:
                log.error("%s", exc)
        self.state = "stopped"
        self._exit = True
        log.info("stopped; torque %s", "off" if not self.torque_on else "kept on")

    def _shutdown_bus(self) -> None:
        if self.bus_open:
            with contextlib.suppress(BusError):
                self.bus.close()
            self.bus_open = False

    # --- commands ---------------------------------------------------------------------------
    def _commands(self) -> None:
        """Apply at most `commands_per_tick` waiting commands (the rest wait a tick)."""
        for _ in range(LIMITS.commands_per_tick):
            try:
                cmd = self.commands.get_nowait()
            except queue.Empty:
                return
            try:
                reply = getattr(self, f"_cmd_{cmd.name}")(**cmd.args) or {"ok": True}
            except BusError as exc:
                reply = {"ok": False, "error": " ".join(exc.lines)}
                self._bus_error(exc)
            except UserError as exc:
                reply = {"ok": False, "error": " ".join(exc.lines)}
            except (TypeError, ValueError, KeyError) as exc:
                reply = {"ok": False, "error": f"{cmd.name}: {exc}"}
            except Exception as exc:  # noqa: BLE001 - a command never takes the loop down
                log.exception("command %s failed", cmd.name)
                reply = {"ok": False, "error": f"{cmd.name}: internal error ({type(exc).__name__})"}
            cmd.finish(reply)

    def _cmd_target(self, track: str, value: list, duration: float = 1.0) -> dict:
        if self.motion is None:
            raise UserError("no motion yet (still starting)")
        if self.motion.paused:
            raise UserError("the choreography is paused: resume it first")
        names = [t.name for t in self.motion.tracks]
        if track not in names:
            raise UserError(f"no track {track!r} (tracks: {', '.join(names)})")
        tr = self.motion.track(track)
        values = np.asarray(value, dtype=float)
        if values.shape != (tr.trajectory.dim,) or not np.all(np.isfinite(values)):
            raise UserError(f"track {track!r} takes {tr.trajectory.dim} finite numbers "
                            f"(got {value!r})")
        if not (isinstance(duration, int | float) and math.isfinite(duration) and
                0 < duration <= 600):
            raise UserError(f"duration must be in (0, 600] s (got {duration!r})")
        t = self.motion.t
        now = tr.trajectory.sample(t).value
        tr.set_trajectory(Trajectory(np.array([t, t + duration]), np.vstack([now, values])))
        return {"ok": True, "track": track, "from": now.tolist(), "to": values.tolist(),
                "t": round(t, 4), "duration": duration}

    def _cmd_load(self, file: str) -> dict:
        if not Path(file).is_file():
            raise UserError(f"{file}: file not found")
        choreo = load_choreography(file, self.robot)
        if self.recorder is not None:
            self._record_stop()
        self.choreography = choreo
        if self.motion is not None:
            q = self.motion.q.copy()
            paused = self.motion.paused
            self.motion = Motion(self.robot, choreo, self.params, q=q,
                                 lead=self.motion.compliance.lead)
            if paused:
                self.motion.pause()
        return {"ok": True, "choreography": choreo.name, "duration": choreo.duration}

    def _cmd_pause(self) -> dict:
        if self.state != "running":
            raise UserError(f"cannot pause while {self.state}")
        assert self.motion is not None
        self.motion.pause()
        self.state = "paused"
        return {"ok": True, "state": self.state}

    def _cmd_hold(self) -> dict:
        if self.state not in ("running", "paused"):
            raise UserError(f"cannot hold while {self.state}")
        self.state = "holding"
        return {"ok": True, "state": self.state}

    def _cmd_resume(self) -> dict:
        if self.state in ("paused", "holding"):
            self._resume_motion()
        elif self.state == "faulted":
            if not self.bus_open:
                raise UserError("the bus is gone; robotd resumes by itself when it is back")
            self._recover("resume")
        else:
            raise UserError(f"nothing to resume while {self.state}")
        return {"ok": True, "state": self.state}

    def _cmd_reboot(self, id: int) -> dict:  # noqa: A002 - the protocol's word
        if id not in self.last_seen:
            raise UserError(f"no servo {id} in the config")
        if self.state != "faulted":
            self._fault(f"reboot of servo {id} requested")
        self.bus.reboot(id)
        return {"ok": True, "id": id, "hardware_error": self.bus.hardware_error(id),
                "state": self.state}

    def _cmd_torque(self, on: bool) -> dict:
        if on:
            raise UserError("torque on goes through the start-up ramp: use resume")
        if self.state != "faulted":
            self._fault("torque off requested")
        self.bus.torque(False)
        self.torque_on = False
        return {"ok": True, "torque": False}

    def _cmd_record(self, action: str, file: str | None = None) -> dict:
        if action == "start":
            if not file:
                raise UserError("record start needs a file")
            if self.motion is None:
                raise UserError("no motion to record yet")
            if self.recorder is not None:
                self._record_stop()
            self.recorder = Recorder(self.motion)
            self.record_path = file
            self._rec_q, self._rec_v = self.motion.q.copy(), self.motion.v.copy()
            return {"ok": True, "recording": file}
        if action == "stop":
            if self.recorder is None:
                raise UserError("not recording")
            path, ticks = self._record_stop()
            return {"ok": True, "file": path, "ticks": ticks}
        raise UserError(f"record: start or stop (got {action!r})")

    def _record_stop(self) -> tuple[str, int]:
        rec, path = self.recorder, self.record_path
        self.recorder, self.record_path = None, None
        assert rec is not None and path is not None
        ticks = len(rec.rows["t"])
        if ticks:
            rec.recording().save(path)
        log.info("recorded %d ticks to %s", ticks, path)
        return path, ticks

    def _cmd_shutdown(self) -> dict:
        self.request_stop()
        return {"ok": True, "state": "stopping"}

    # --- status -----------------------------------------------------------------------------
    def _status_line(self) -> str:
        s = self.stats.summary()
        return f"{self.state} {s['rate_hz'] or 0:.1f} Hz" + (f": {self.reason}"
                                                             if self.reason else "")

    def _publish(self, now: float) -> None:
        """Hand a snapshot to the socket thread (every 50 ms); the socket thread formats it."""
        if now - self._last_status < 0.05 and self.state == self._snapshot.get("state"):
            return
        self._last_status = now
        snapshot = {"state": self.state, "reason": self.reason, "now": now,
                    "stats": self.stats, "solution": self.solution, "present": self.present,
                    "goals": self.goals.copy(), "torques": self.torques.copy(),
                    "planned": self.planned.copy(),
                    "last_seen": dict(self.last_seen),
                    "t": None if self.motion is None else self.motion.t,
                    "corrected": self.corrected, "invalid": self.invalid,
                    "torque": self.torque_on, "recording": self.record_path,
                    "choreography": self.choreography.name}
        with self._status_lock:
            self._snapshot = snapshot
        if self.notifier.watchdog_interval and now - self._last_watchdog >= \
                self.notifier.watchdog_interval:
            self._last_watchdog = now
            self.notifier.watchdog()
            self.notifier.status(self._status_line())

    def status(self) -> dict:
        """The status object (socket thread): state, loop and solver figures, ZMP, servos."""
        with self._status_lock:
            snap = dict(self._snapshot)
        if "stats" not in snap:
            return {"state": snap.get("state", self.state), "reason": self.reason}
        sol, present, now = snap["solution"], snap["present"], snap["now"]
        servos = []
        for k, j in enumerate(self.joints):
            st = present.servos.get(j.id) if present else None
            seen = snap["last_seen"][j.id]
            servos.append({
                "id": j.id, "joint": j.name,
                "present": None if st is None or st.position is None else round(st.position, 5),
                "goal": round(float(snap["goals"][k]), 5),
                "planned": (round(float(snap["planned"][k]), 5)
                            if np.isfinite(snap["planned"][k]) else None),
                "planned_torque": (round(float(snap["torques"][k]), 4)
                                   if np.isfinite(snap["torques"][k]) else None),
                "temperature": None if st is None else st.temperature,
                "error": 0 if st is None else st.error,
                "missing_ms": round(1e3 * (now - seen), 1) if seen else None})
        return {"state": snap["state"], "reason": snap["reason"], **snap["stats"].summary(),
                "choreography": snap["choreography"],
                "t": None if snap["t"] is None else round(snap["t"], 4),
                "zmp": None if sol is None else [round(float(x), 5) for x in sol.zmp],
                "zmp_margin": None if sol is None else round(float(sol.zmp_margin), 5),
                "valid": None if sol is None else bool(sol.valid),
                "corrected_ticks": snap["corrected"], "invalid_ticks": snap["invalid"],
                "tracks": None if sol is None else {k: round(v, 6) for k, v in
                                                    sol.track_errors.items()},
                "torque": snap["torque"], "recording": snap["recording"],
                "read": None if present is None else present.method, "servos": servos}
