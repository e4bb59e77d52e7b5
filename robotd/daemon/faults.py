"""Faults (part of the loop kernel): the reads taken (hardware errors, silent servos), the
fault itself (torque off or hold, as configured), a bus that vanished and is reopened, and the
recovery through the start-up ramp."""

from __future__ import annotations

import logging
from typing import Any

from robotd.bus.base import BusError, BusGone, Present
from robotd.solver import Solution

log = logging.getLogger("robotd.daemon")

REOPEN_EVERY = 1.0  # s between attempts to reopen a vanished bus


class Faults:
    """The kernel's fault handling; `solver_failed`: the last fault was the solver's (resume
    recovers it); `held_for`: how long the plan has held its pose on end (s of motion)."""

    def __init__(self, kernel: Any):
        self.kernel = kernel
        self.solver_failed = False
        self.next_reopen = 0.0
        self.held_for = 0.0

    def held_too_long(self, sol: Solution, dt: float) -> bool:
        """A plan that holds its pose (no try kept the strict constraints, the tick not
        integrated) for `control.fault.max_hold` s on end faults the robot: the last valid goals
        stay, and `resume` recovers the motion where the body is (`Motion.recover`). True when
        this tick faulted."""
        self.held_for = self.held_for + dt if sol.held else 0.0
        limit = self.kernel.cfg.fault.max_hold
        if limit is None or self.held_for < limit - 1e-9:
            return False
        held, self.held_for = self.held_for, 0.0
        self.solver_failed = True
        self.fault(f"the plan has held its pose for {held:.2f} s (control.fault.max_hold "
                   f"{limit:g} s): {sol.hold_reason}; the last valid goals are held")
        return True

    def take_present(self, present: Present) -> None:
        """A read made on the wire: the readings, who answered and who did not (silence)."""
        k = self.kernel
        k.present = present
        k.readings.take(present)
        k.silence.take(present, k.loop_now())
        for dxl_id in present.servos:
            k.last_seen[dxl_id] = present.t
        for dxl_id in present.alerts:
            if k.state not in ("faulted", "starting"):
                errors = k.bus.hardware_error(dxl_id)
                name = self.joint_name(dxl_id)
                self.fault(f"servo {dxl_id} ({name}) hardware error: "
                           f"{', '.join(errors) or 'alert'}")

    def check_servos(self) -> None:
        k = self.kernel
        if k.state not in ("running", "paused", "holding", "ramping", "teaching"):
            return
        window = k.cfg.fault.reply_window
        silent = k.silence.silent()
        if silent:
            names = ", ".join(f"{i} ({self.joint_name(i)})" for i in silent)
            reads = min(k.silence.misses(i) for i in silent)
            self.fault(f"no reply from servo {names} for more than {1e3 * window:.0f} ms "
                       f"({reads}+ reads unanswered)")

    def joint_name(self, key: int) -> str:
        k = self.kernel
        if key in k.servo_keys:
            return k.joints[k.servo_keys.index(key)].name
        describe = getattr(k.bus, "describe", None)  # a joint's second servo, a bus's key
        return describe(key) if describe is not None else "?"

    def fault(self, reason: str) -> None:
        k = self.kernel
        if k.state == "faulted":
            return
        log.error("fault: %s", reason)
        for hook in k.hooks.on_fault:  # teaching takes its pose, a timed command is cancelled
            hook(reason)
        k.state = "faulted"
        k.reason = reason
        k.ramp = None
        if k.cfg.fault.action == "torque_off" and k.bus_open:
            try:
                k.bus.torque(False)
                k.torque_on = False
            except BusError as exc:
                log.error("%s", exc)

    def bus_error(self, exc: BusError) -> None:
        k = self.kernel
        if isinstance(exc, BusGone):
            if k.bus_open:
                k.bus.close_gone()  # of several buses, only the one that vanished
            k.bus_open = False
            k.read_pending = False
            self.fault(f"bus gone: {exc}; reopening every {REOPEN_EVERY:g} s")
            self.next_reopen = k.clock.now() + REOPEN_EVERY
        else:
            self.fault(str(exc))

    def faulted_step(self, now: float) -> None:
        k = self.kernel
        # a bounded run (`--duration`) never waits for an operator's `resume` for ever: its
        # duration counts from the motion's start, or from the loop's when it faulted before
        began = k.started_at if k.started_at is not None else k.loop_started
        if k.duration is not None and began is not None and \
                now - began > k.duration and not k.stop.ended_faulted:
            log.error("the run's --duration of %g s passed while faulted (%s): stopping",
                      k.duration, k.reason)
            k.stop.ended_faulted = True
            k.request_stop()
        if not k.bus_open:
            if now >= self.next_reopen:
                self.next_reopen = now + REOPEN_EVERY
                try:
                    self.recover("bus back")
                except BusError as exc:
                    if k.bus_open:
                        k.bus.close()
                        k.bus_open = False
                    log.debug("reopen failed: %s", exc)
                    k.state = "faulted"
            return
        if k.cfg.fault.action == "hold" and k.goals_valid and k.torque_on:
            k.write(k.goals)

    def resume(self, why: str) -> None:
        """An operator's resume from a fault: a solver failure is recovered first (targets held
        where the body is, at rest: the next ticks are well-posed; q is unchanged, so the
        ramp's target, the last valid goals, still matches)."""
        k = self.kernel
        if self.solver_failed and k.motion is not None:
            k.motion.recover()
            self.solver_failed = False
        self.recover(why)

    def recover(self, why: str) -> None:
        """Back through the start-up sequence and ramp to the pose the motion holds."""
        k = self.kernel
        target = k.goals.copy()
        # READY=1 went out when the motion first started: from then on it is resumed.
        then = k.resume_motion if k.ready_sent else k.start_motion
        k.silence.reset()  # afresh from the bring-up's read of every servo
        k.bringup.bring_up(target, then, why)
        k.reason = ""
        for key in k.last_seen:
            k.last_seen[key] = 0.0
        log.info("%s: recovering through the start-up ramp", why)
