"""`robotd mockbus`: the mock bus of a robot config served on pseudo-terminals, one per bus of
the config (`bus:` or every one of `buses:`).

Output: for a one-bus config, the pty's path (or `--link`'s) on one line; for several buses, one
line per bus, `bus NAME: PATH` (with `--link L`, each bus's link is `L.NAME`).

Fault flags name a servo by its id, or BUS/ID where the id is on several buses; `--vanish`
takes BUS/ in front to make only that bus vanish (all of them otherwise). Fault times
(--silent ID:START[:DUR], --overload ID:T, --vanish START:DUR) count from the bus's start, or,
written '+S', from the first torque-on any servo of that bus receives. Start-up faults:
`--late-ping ID:DELAY_MS[:COUNT]` makes a servo's first COUNT ping replies (default 1; 0: all)
come DELAY_MS late (after the host's packet timeout: the next exchange meets them), and
`--short-reads P` cuts each reply short (a random tail lost) with probability P until the
first torque-on."""

from __future__ import annotations

import signal
import sys
import threading
from typing import IO

from robotd.bus.mock.bus import Faults, MockBus, Window
from robotd.bus.mock.pty import PtyServer
from robotd.bus.mock.servo import VirtualServo
from robotd.core.errors import UserError
from robotd.servos.map import ServoJoint, ServoMap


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


class _Target:
    """Which bus a fault flag's servo id is on."""

    def __init__(self, servos: ServoMap):
        self.buses = servos.bus_names
        self.where: dict[int, list[str]] = {}
        for j in servos.joints:
            for servo in j.servos():
                self.where.setdefault(servo.id, []).append(j.bus)

    def split(self, text: str, flag: str) -> tuple[str | None, str]:
        """'BUS/rest' → (BUS, rest); 'rest' → (None, rest)."""
        if "/" not in text:
            return None, text
        bus, rest = text.split("/", 1)
        if bus not in self.buses:
            raise UserError(f"{flag}: no bus {bus!r} (got {text!r}, expected one of "
                            f"{', '.join(self.buses)})")
        return bus, rest

    def servo(self, text: str, flag: str, form: str) -> tuple[str, str]:
        """(bus, the text after BUS/) of a flag whose first field is a configured servo id."""
        bus, rest = self.split(text, flag)
        try:
            dxl_id = int(rest.split(":")[0])
        except ValueError:
            raise UserError(f"{flag}: expected {form} (got {text!r})") from None
        on = [b for b in self.where.get(dxl_id, []) if bus is None or b == bus]
        if not on:
            raise UserError(f"{flag}: expected {form} with a configured id (got {text!r})")
        if len(on) > 1:
            raise UserError(f"{flag}: id {dxl_id} is on buses {', '.join(on)} (got {text!r}, "
                            f"expected BUS/{rest})")
        return on[0], rest

    def servo_numbers(self, text: str, flag: str, form: str, counts: tuple[int, ...]
                      ) -> tuple[str, str, list[float]]:
        """(bus, the text after BUS/, its numbers) of a servo's flag with `counts` fields."""
        bus, rest = self.servo(text, flag, form)
        parts = parse_window(rest, flag)
        if len(parts) not in counts:
            raise UserError(f"{flag}: expected {form} with a configured id (got {text!r})")
        return bus, rest, parts


def faults_from_args(args, servos: ServoMap) -> dict[str, Faults]:
    """Each bus's faults (by bus name) from the command line."""
    target = _Target(servos)
    extra = dict(corrupt_fraction=args.corrupt, delay=args.delay,
                 short_reads=args.short_reads)
    faults = {name: Faults(**extra) for name in target.buses}
    for text in args.silent:
        bus, rest, parts = target.servo_numbers(text, "--silent", "ID:START[:DURATION]", (2, 3))
        faults[bus].silent.setdefault(int(parts[0]), []).append(
            Window(parts[1], parts[2] if len(parts) == 3 else float("inf"),
                   _after_torque(rest, 1)))
    for text in args.overload:
        bus, rest, parts = target.servo_numbers(text, "--overload", "ID:TIME", (2,))
        faults[bus].overload[int(parts[0])] = parts[1]
        if _after_torque(rest, 1):
            faults[bus].overload_after_torque.add(int(parts[0]))
    for text in args.vanish:
        bus, rest = target.split(text, "--vanish")
        parts = parse_window(rest, "--vanish")
        if len(parts) != 2:
            raise UserError(f"--vanish: expected [BUS/]START:DURATION (got {text!r})")
        for name in [bus] if bus else target.buses:
            faults[name].vanish.append(Window(parts[0], parts[1], _after_torque(rest, 0)))
    for text in args.late_ping:
        bus, rest = target.servo(text, "--late-ping", "ID:DELAY_MS[:COUNT]")
        parts = parse_window(rest, "--late-ping")
        if len(parts) not in (2, 3) or parts[1] < 0 or (len(parts) == 3 and parts[2] < 0):
            raise UserError(f"--late-ping: expected ID:DELAY_MS[:COUNT] with a configured id, "
                            f"DELAY_MS ≥ 0, COUNT ≥ 0 (got {text!r})")
        faults[bus].late_ping[int(parts[0])] = (parts[1] / 1e3,
                                                int(parts[2]) if len(parts) == 3 else 1)
    for text in args.hand:
        after_read = text.count(":@") == 1  # ID:TICKS:@START
        bus, rest, parts = target.servo_numbers(text.replace(":@", ":"), "--hand",
                                                "ID:TICKS[:[+|@]START]", (2, 3))
        faults[bus].hand[int(parts[0])] = parts[1]
        if len(parts) == 3:
            faults[bus].hand_from[int(parts[0])] = parts[2]
            if after_read:
                faults[bus].hand_after_read.add(int(parts[0]))
            elif _after_torque(rest, 2):
                faults[bus].hand_after_torque.add(int(parts[0]))
    for text in args.grip:
        bus, _, parts = target.servo_numbers(text, "--grip", "ID:TICKS", (2,))
        faults[bus].grip[int(parts[0])] = parts[1]
    if not 0 <= args.corrupt < 1:
        raise UserError(f"--corrupt: out of range (got {args.corrupt}, expected 0 ≤ f < 1)")
    if not 0 <= extra["short_reads"] < 1:
        raise UserError(f"--short-reads: out of range (got {extra['short_reads']}, expected "
                        "0 ≤ P < 1)")
    return faults


class _SharedTrace:
    """One trace file written by every bus's server thread, a line at a time."""

    def __init__(self, path: str):
        self.file = open(path, "w", buffering=1)  # noqa: SIM115 - closed by close()
        self.lock = threading.Lock()

    def write(self, text: str) -> None:
        with self.lock:
            self.file.write(text)

    def close(self) -> None:
        self.file.close()


def mock_buses(servos: ServoMap, faults: dict[str, Faults], trace=None, seed: int = 0
               ) -> dict[str, MockBus]:
    """One MockBus per bus of the servo map, with that bus's servos (named when several)."""
    out = {}
    for k, spec in enumerate(servos.buses):
        name = spec.name
        table = {s.id: s.servo for j in servos.on(name) for s in j.servos()}
        if not table:
            continue
        out[name] = MockBus.from_table(table, baudrate=spec.baudrate, faults=faults[name],
                                       trace=trace, seed=seed + k,
                                       name=name if len(servos.buses) > 1 else None)
        for j in servos.joints:
            if j.bus == name and j.pair is not None:
                couple(out[name].servos[j.id], out[name].servos[j.pair.id], j)
    return out


def couple(first: VirtualServo, second: VirtualServo, joint: ServoJoint) -> None:
    """Two servos on one joint are one shaft when they start: the second where the first's
    reading of the joint puts it (each then moves on its own, so one can be blocked or slip)."""
    primary, partner = joint.servos()
    m = first.model

    def ticks_of(servo: ServoJoint, ticks: float) -> float:
        return m.center_ticks + servo.servo_angle(primary.position(
            (ticks - m.center_ticks) / m.ticks_per_rad)) * m.ticks_per_rad

    second.position = ticks_of(partner, first.position)
    second.set("goal_position", int(round(ticks_of(partner, first.get("goal_position")))))
    second.sync_present()


def serve(servos: ServoMap, args, out: IO[str] = sys.stdout) -> int:
    """Serve the mock bus of every bus of `servos` on its pseudo-terminal until a signal."""
    faults = faults_from_args(args, servos)
    trace = _SharedTrace(args.trace) if args.trace else None
    buses = mock_buses(servos, faults, trace, args.seed)
    several = servos.named
    servers = {name: PtyServer(bus, link=(f"{args.link}.{name}" if several else args.link)
                               if args.link else None)
               for name, bus in buses.items()}
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: done.set())
    try:
        for name, server in servers.items():
            address = server.start()
            print(f"bus {name}: {address}" if several else address, file=out, flush=True)
        done.wait()
    finally:
        for server in servers.values():
            server.stop()
        if trace is not None:
            trace.close()
    return 0
