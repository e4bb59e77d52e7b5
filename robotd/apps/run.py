"""`robotd run`: build the robot, the bus and the daemon, serve the control socket, handle
signals, and run the loop until it stops. Called by `robotd.apps.cli`.

Signals: TERM, INT, HUP and QUIT all begin the same safe stop (the stop ramp, torque as
configured; the signal is logged); another one while stopping is logged and changes nothing.
USR1 prints every thread's stack (faulthandler). The exit status is `Daemon.run`'s (EXIT_* in
`robotd.daemon.stop`): 0 clean stop with torque as configured, 1 internal error, 2 start-up
failure, 3 torque state unknown or not as configured (the bus gone), 4 a recording not saved,
5 `--duration` ran out while faulted.
"""

from __future__ import annotations

import argparse
import faulthandler
import logging
import signal
from pathlib import Path

from robotd.choreography.select import choreography_for
from robotd.core.errors import UserError
from robotd.core.extras import need_mujoco
from robotd.daemon.buses import build_bus
from robotd.daemon.logs import setup
from robotd.daemon.loop import Daemon
from robotd.daemon.parts.leader import attach_leader
from robotd.daemon.server import ControlServer
from robotd.model.robot import load_robot

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT)

log = logging.getLogger("robotd")


def _directory(flag: str | None, configured: str, config_path: Path) -> Path:
    """A flag's directory, else the config's (relative: to the config file's directory)."""
    if flag:
        return Path(flag).absolute()
    path = Path(configured)
    return path if path.is_absolute() else (config_path.parent / path).absolute()


def install_signal_handlers(request_stop) -> None:
    """Every stop signal begins the same safe stop; the handler only records the signal (the
    loop logs it at its next tick)."""

    def handler(signum: int, _frame) -> None:
        request_stop(f"signal {signal.Signals(signum).name}")

    for sig in STOP_SIGNALS:
        signal.signal(sig, handler)


def record_from_start(daemon, file: str) -> None:
    """`--record FILE`: `record start FILE` (a .npz or .mcap name in the recordings directory)
    posted before the loop starts, so the recording begins with the motion's first tick; the
    daemon's stop saves it."""
    daemon.post("record", {"action": "start", "file": file}, lambda reply: None if
                reply.get("ok") else log.error("--record %s: %s", file, reply.get("error")))


def run(args: argparse.Namespace) -> int:
    setup()
    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 PID` prints every thread's stack
    robot = load_robot(args.config)
    choreo = choreography_for(robot, args.choreography)
    files = robot.config.control.files
    choreography_dir = _directory(args.choreography_dir, files.choreographies,
                                  Path(robot.path))
    recording_dir = _directory(args.recording_dir, files.recordings,
                               Path(robot.path))
    if args.sim:
        if args.port:
            raise UserError("--port: not with --sim (the simulated robot has no port)")
        need_mujoco()
        from robotd.sim import sim_bus  # lazy: mujoco (the sim extra)

        bus = sim_bus(robot)
        where = f"the simulated robot ({bus.world.source})"
    else:
        bus, where = build_bus(robot, args.port)
    daemon = Daemon(robot, bus, choreo, args.rate, args.duration,
                    choreography_dir=choreography_dir, recording_dir=recording_dir)
    leader = None
    if getattr(args, "leader", None):  # teleoperation: a leader arm's joints or tool lead
        leader = attach_leader(daemon, args.leader, args.leader_port,
                               getattr(args, "leader_track", None))
    install_signal_handlers(daemon.request_stop)
    server = ControlServer(daemon, args.socket or robot.config.control.socket)
    server.start()
    network = None
    if robot.config.network.enabled:  # off: robotd.network (and zenoh) never imported
        from robotd.network.node import open_network  # lazy: zenoh, an optional extra

        try:
            network = open_network(daemon, robot)
        except BaseException:
            server.stop()
            raise
    log.info("robotd %s: %s, %d servos on %s, socket %s", __import__("robotd").__version__,
             robot.name, len(bus.joints), where, server.path)
    log.info("choreographies from %s, recordings into %s", choreography_dir, recording_dir)
    if getattr(args, "record", None):
        record_from_start(daemon, args.record)
    try:
        return daemon.run()
    finally:
        if network is not None:
            network.stop()
        if leader is not None:
            leader.close()
        server.stop()
