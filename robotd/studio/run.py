"""`robotd studio CONFIG [CHOREO] [--mocap CLIP]` and `robotd studio --attach SOCKET
[--control]`: build the source, serve the page, print its address with its token, run until
Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from robotd.choreography import Choreography
from robotd.choreography.schema import ChoreographySpec
from robotd.choreography.select import choreography_for
from robotd.core.errors import UserError
from robotd.model.robot import Robot, load_robot
from robotd.solver import SolverParams
from robotd.studio import keyframes
from robotd.studio.attach import Attached
from robotd.studio.gate import is_loopback
from robotd.studio.live import LiveSolver
from robotd.studio.mocap import Mocap
from robotd.studio.playback import Playback, read_recording
from robotd.studio.token import token_from

OpenMocap = Callable[[Robot], Mocap]  # reads a motion capture clip for the robot


@dataclass(frozen=True)
class StudioArgs:
    """What `robotd studio` was asked (the CLI's arguments, typed)."""

    config: str | None
    choreography: str | None = None
    host: str = "127.0.0.1"
    port: int = 8080
    attach: str | None = None
    recordings: tuple[str, ...] = ()
    balance: bool = True
    ghost: bool = True
    save: str | None = None
    rate: float | None = None
    control: bool = False  # attached: send the daemon drags and teach (else only draw it)
    token_file: str | None = None  # the fixed token's file (else ROBOTD_STUDIO_TOKEN, else new)


def studio_args(ns: argparse.Namespace) -> StudioArgs:
    return StudioArgs(ns.config, ns.choreography, ns.host, ns.port, ns.attach,
                      tuple(ns.recording or ()), not ns.no_balance, not ns.no_ghost, ns.save,
                      ns.rate, ns.control, ns.token_file)


def need_viser() -> None:
    """A one-line UserError unless viser (the studio extra) is installed."""
    try:
        import viser  # noqa: F401  # lazy: viser, the studio extra (only checked here)
    except ImportError:
        raise UserError("robotd studio needs viser: pip install 'robotd[studio]'") from None


def _check(a: StudioArgs) -> None:
    if not 1 <= a.port <= 65535:
        raise UserError(f"--port: {a.port}; allowed: 1 to 65535")
    if a.control and a.attach is None:
        raise UserError("--control: only with --attach SOCKET (a standalone studio drives its "
                        "own solver, never a robot)")


def _attached(a: StudioArgs, token: str):  # noqa: ANN202 - a Studio (viser imported late)
    """The studio of a running daemon (`--attach`)."""
    from robotd.studio.app import Studio  # lazy: viser, the studio extra

    assert a.attach is not None
    source = Attached(a.attach, a.config, control=a.control)
    robot = source.robot
    try:
        if a.recordings:
            raise UserError("--recording: not with --attach (open recordings in a "
                            "standalone studio)")
        # keyframes authored here (from the daemon's targets or a pose taught by hand):
        # CHOREO's, or a position track on every frame that is not a contact's
        spec = keyframes.read_spec(a.choreography) if a.choreography is not None else \
            keyframes.default_spec(robot, "taught")
        return Studio(robot, source, host=a.host, port=a.port, spec=spec,
                      save_to=a.save or f"{spec.name or 'taught'}_studio.yaml", token=token)
    except BaseException:
        source.stop()
        raise


def _authored(a: StudioArgs, robot: Robot) -> tuple[ChoreographySpec, Choreography]:
    """The choreography a standalone studio authors and runs: CHOREO, else the config's, else
    the default keyframes; without balance tracks with --no-balance."""
    if a.choreography is not None:
        spec = keyframes.read_spec(a.choreography)
        choreography = choreography_for(robot, a.choreography)
    elif robot.config.choreography is not None:
        path = str((robot.path.parent / robot.config.choreography).resolve())
        spec = keyframes.read_spec(path)
        choreography = choreography_for(robot, path)
    else:
        spec = keyframes.default_spec(robot)
        choreography = keyframes.build(spec, robot)
    if not a.balance:
        spec.balance = False
        choreography.balance = False
    return spec, choreography


def _standalone(a: StudioArgs, token: str,
                mocap: OpenMocap | None):  # noqa: ANN202 - a Studio (viser imported late)
    """The studio over its own solver (CONFIG [CHOREO]), with a motion capture clip (`mocap`:
    it reads the clip for the robot)."""
    from robotd.studio.app import Studio  # lazy: viser, the studio extra

    if a.config is None:
        raise UserError("robotd studio: give a robot CONFIG (or --attach SOCKET)")
    robot = load_robot(a.config)
    clip = mocap(robot) if mocap is not None else None  # a bad clip: one line, nothing started
    spec, choreography = _authored(a, robot)
    playback = Playback([read_recording(p, robot) for p in a.recordings]) \
        if a.recordings else None
    params = SolverParams.from_robot(robot, a.rate)
    source = LiveSolver(robot, choreography, params, ghost=a.ghost)
    source.start()
    try:
        name = Path(clip.info.name).stem if clip is not None else choreography.name
        save_to = a.save or f"{name}_studio.yaml"
        return Studio(robot, source, host=a.host, port=a.port, spec=spec, playback=playback,
                      save_to=save_to, token=token, mocap=clip)
    except BaseException:
        source.stop()
        raise


def open_studio(a: StudioArgs,
                mocap: OpenMocap | None = None):  # noqa: ANN201 - a Studio (viser late)
    """The Studio for these arguments, serving (the caller closes it); `mocap` reads the
    motion capture clip for the robot (`--mocap`: the `studio` command gets it from
    `robotd.retarget`)."""
    need_viser()
    _check(a)
    token, _ = token_from(a.token_file)
    if a.rate is not None and not 1 <= a.rate <= 2000:
        raise UserError(f"--rate: out of range (got {a.rate:g}, expected 1 to 2000 Hz)")
    if a.attach is not None:
        if mocap is not None:
            raise UserError("--mocap: not with --attach")
        return _attached(a, token)
    return _standalone(a, token, mocap)


def notes(a: StudioArgs, port: int, token: str) -> list[str]:
    """What the user should know beside the address: read-only or in control, and how to
    reach it from elsewhere (on another host: the warning that it is plain HTTP)."""
    out = []
    if a.attach is not None:
        out.append("in control: drags move the daemon's targets; teach asks in the page first"
                   if a.control else "read-only: it draws the daemon and sends it nothing "
                   "(--control to drive it)")
    if is_loopback(a.host):
        out.append(f"from another machine: ssh -N -L {port}:localhost:{port} USER@THIS-HOST, "
                   f"then open http://localhost:{port}/?token={token}")
    else:
        print(f"robotd studio: warning: serving on {a.host}, not loopback: the page, its "
              "token and every drag cross the network as plain HTTP, readable and replayable "
              "by anyone on the way. Prefer --host 127.0.0.1 and an SSH tunnel: ssh -N -L "
              f"{port}:localhost:{port} USER@THIS-HOST", file=sys.stderr, flush=True)
    return out


def main(a: StudioArgs, mocap: OpenMocap | None = None) -> int:
    """`robotd studio`: serve until Ctrl-C or SIGTERM."""
    studio = open_studio(a, mocap)
    done = threading.Event()

    def stop(signum: int, frame: object) -> None:
        done.set()

    old = signal.signal(signal.SIGTERM, stop)
    try:
        print(f"robotd studio: {studio.url}  ({studio.robot.name}; Ctrl-C to stop)", flush=True)
        for line in notes(a, studio.port, studio.token):
            print(f"  {line}", flush=True)
        while not done.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old)
        studio.close()
    print("robotd studio: stopped", file=sys.stderr)
    return 0
