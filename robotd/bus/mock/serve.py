"""`robotd mockbus`: the mock bus of a robot config served on a pseudo-terminal.

Fault times (--silent ID:START[:DUR], --overload ID:T, --vanish START:DUR) count from the bus's
start, or, written '+S', from the first torque-on any servo receives."""

from __future__ import annotations

import signal
import sys
import threading
from typing import IO

from robotd.bus.mock.bus import Faults, MockBus, Window
from robotd.bus.mock.pty import PtyServer
from robotd.errors import UserError
from robotd.model.robot import Robot


def parse_window(text: str, flag: str) -> list[float]:
    """The numbers of 'ID:START[:DURATION]' or 'START:DURATION', for fault flags."""
    try:
        return [float(x) for x in text.split(":")]
    except ValueError:
        raise UserError(f"{flag}: not numbers (got {text!r}, expected e.g. 7:2.0:1.5, or "
                        f"7:+2.0:1.5 for 2 s after the first torque-on)") from None


def _after_torque(text: str, index: int) -> bool:
    """A START written '+S' counts from the first torque-on any servo receives, not from the
    bus's start (so a fault hits a running robot however long the client took to start)."""
    parts = text.split(":")
    return index < len(parts) and parts[index].strip().startswith("+")


def faults_from_args(args, robot: Robot) -> Faults:
    faults = Faults(corrupt_fraction=args.corrupt, delay=args.delay)
    ids = {j.id for j in robot.joints}
    for text in args.silent:
        parts = parse_window(text, "--silent")
        if len(parts) not in (2, 3) or int(parts[0]) not in ids:
            raise UserError(f"--silent: expected ID:START[:DURATION] with a configured id "
                            f"(got {text!r})")
        faults.silent.setdefault(int(parts[0]), []).append(
            Window(parts[1], parts[2] if len(parts) == 3 else float("inf"),
                   _after_torque(text, 1)))
    for text in args.overload:
        parts = parse_window(text, "--overload")
        if len(parts) != 2 or int(parts[0]) not in ids:
            raise UserError(f"--overload: expected ID:TIME with a configured id (got {text!r})")
        faults.overload[int(parts[0])] = parts[1]
        if _after_torque(text, 1):
            faults.overload_after_torque.add(int(parts[0]))
    for text in args.vanish:
        parts = parse_window(text, "--vanish")
        if len(parts) != 2:
            raise UserError(f"--vanish: expected START:DURATION (got {text!r})")
        faults.vanish.append(Window(parts[0], parts[1], _after_torque(text, 0)))
    if not 0 <= args.corrupt < 1:
        raise UserError(f"--corrupt: out of range (got {args.corrupt}, expected 0 ≤ f < 1)")
    return faults


def serve(robot: Robot, args, out: IO[str] = sys.stdout) -> int:
    faults = faults_from_args(args, robot)
    trace = open(args.trace, "w", buffering=1) if args.trace else None  # noqa: SIM115
    bus = MockBus.from_table({j.id: j.servo for j in robot.joints},
                             baudrate=robot.config.bus.baudrate, faults=faults, trace=trace,
                             seed=args.seed)
    server = PtyServer(bus, link=args.link)
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: done.set())
    print(server.start(), file=out, flush=True)
    try:
        done.wait()
    finally:
        server.stop()
        if trace is not None:
            trace.close()
    return 0
