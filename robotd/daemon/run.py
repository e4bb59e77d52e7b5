"""`robotd run`: build the robot, the bus and the daemon, serve the control socket, handle
signals, and run the loop until it stops. Called by `robotd.cli`."""

from __future__ import annotations

import argparse

from robotd.cli_common import choreography_for, need_mujoco
from robotd.errors import UserError
from robotd.model.robot import load_robot


def run(args: argparse.Namespace) -> int:
    import signal

    from robotd.bus.dynamixel import DynamixelBus
    from robotd.daemon import Daemon
    from robotd.daemon.logs import setup
    from robotd.daemon.server import ControlServer

    setup()
    import faulthandler

    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 PID` prints every thread's stack
    robot = load_robot(args.config)
    choreo = choreography_for(robot, args.choreography)
    b = robot.config.bus
    if args.sim:
        if args.port:
            raise UserError("--port: not with --sim (the simulated robot has no port)")
        need_mujoco()
        from robotd.bus.sim import SimBus

        bus = SimBus(robot)
    else:
        bus = DynamixelBus(robot.joints, args.port or b.port, b.baudrate, b.protocol,
                           b.return_delay, b.latency_timer)
    daemon = Daemon(robot, bus, choreo, args.rate, args.duration)
    server = ControlServer(daemon, args.socket or robot.config.control.socket)
    server.start()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: daemon.request_stop())
    import logging

    log = logging.getLogger("robotd")
    where = (f"the simulated robot ({bus.world.source})" if args.sim else
             f"{args.port or b.port} at {b.baudrate} bit/s")
    log.info("robotd %s: %s, %d servos on %s, socket %s", __import__("robotd").__version__,
             robot.name, len(bus.joints), where, server.path)
    try:
        return daemon.run()
    finally:
        server.stop()
