"""`robotd studio`: the web page (viser) and its panel, over a source of Views.

Sources: `LiveSolver` (standalone: the studio plans the choreography itself) or `Attached` (a
running daemon's state stream). A drawing thread takes the source's newest View (or the
timeline's tick while a recording plays) about `LIMITS.studio_scene_hz` times a second and moves
the scene's nodes; a drag of a gizmo becomes a target change queued to the source. The scene never
calls the solver and the solver never waits for the scene.

Access: the page and its websocket answer only a browser with the studio's token (`gate.Gate`);
an attached studio drives the daemon only when its source was opened with `control` (else it
draws the daemon and sends it nothing: no gizmos, no teach panel), and a torque change (teach)
waits for a confirmation in the page of the browser that asked for it. Every command it sends
names the studio's address and the browser's (the daemon logs them).
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import viser
from viser import _messages

from robotd.choreography.schema import ChoreographySpec
from robotd.core.bounds import LIMITS
from robotd.core.errors import UserError
from robotd.model.robot import Robot
from robotd.studio.attach import Attached
from robotd.studio.browsers import Browsers
from robotd.studio.drags import Drags
from robotd.studio.drawing import Drawing
from robotd.studio.figure import figure_of
from robotd.studio.gate import Gate, serving
from robotd.studio.keyframe_editor import KeyframeEditor
from robotd.studio.live import Handle, LiveSolver, View
from robotd.studio.live_panel import LivePanel
from robotd.studio.messages import Messages
from robotd.studio.mocap import Mocap
from robotd.studio.mocap_panel import MocapPanel
from robotd.studio.playback import Playback
from robotd.studio.scene import Scene
from robotd.studio.source import Source
from robotd.studio.teaching import Teaching
from robotd.studio.timeline import Timeline
from robotd.studio.token import new_token

__all__ = ["Source", "Studio"]

log = logging.getLogger("robotd.studio")


class Studio:
    """The studio on `host:port` for `robot`, drawing `source` (and `playback`, if any).
    `spec` is the choreography being authored: keyframes captured from the targets (the
    studio's own solver, or the daemon's), or, attached, from a pose taught by hand.
    `token`: the secret a browser needs (default: a new random one; `url` carries it).
    `mocap`: a motion capture clip, its person drawn beside the robot and retargeted from the
    panel into `spec` (`MocapPanel`; standalone only)."""

    def __init__(self, robot: Robot, source: Source, *, host: str = "127.0.0.1",
                 port: int = 8080, spec: ChoreographySpec | None = None,
                 playback: Playback | None = None, save_to: str | None = None,
                 token: str | None = None, mocap: Mocap | None = None):
        if mocap is not None and (not isinstance(source, LiveSolver) or spec is None):
            raise UserError("--mocap: only in a standalone studio (it retargets into its own "
                            "solver's choreography)")
        self.robot = robot
        self.source = source
        self.playback = playback
        self.figure = figure_of(robot)
        self.token = token or new_token()
        self.gate = Gate(self.token, host)
        self.server = self._serve(host, port)
        self.host, self.port = host, self.server.get_port()
        self.gate.port = self.port
        # attached without control: the daemon is only drawn (no gizmo, no teach panel)
        self.control = bool(getattr(source, "control", True))
        self.browsers = Browsers(self.server, self.address)
        with contextlib.suppress(Exception):  # no tunnel to viser's share service, ever
            self.server._websock_server.unregister_handler(_messages.ShareUrlRequest)
        if isinstance(source, Attached):
            source.client = f"robotd studio {self.address}"
        self.scene = Scene(self.server, robot, self.figure)
        self.messages = Messages()
        self.drags = Drags(source, self.browsers, self.messages, self.control)
        self.editor = KeyframeEditor(robot, source, spec, self.messages, self._rebind)
        self.teaching = Teaching(source, self.control, self.browsers, self.messages)
        self._stop = threading.Event()
        self._camera(wide=mocap is not None)
        self.mocap: MocapPanel | None = None
        self.drawing = self._panel(save_to, mocap)
        if isinstance(source, LiveSolver):
            source.on_error = self.messages.say
        self._thread = threading.Thread(target=self._draw_loop, name="studio-draw", daemon=True)
        self._thread.start()

    def _serve(self, host: str, port: int) -> viser.ViserServer:
        try:
            # (viser prints its own banner with the bare address, which would only get the 403
            # page: the caller prints `url`)
            with serving(self.gate), contextlib.redirect_stdout(io.StringIO()):
                return viser.ViserServer(host=host, port=port, verbose=False)
        except OSError as exc:
            raise UserError(f"studio: cannot listen on {host}:{port} ({exc.strerror or exc}); "
                            "allowed: a free port (--port)") from None

    @property
    def address(self) -> str:
        """The studio's bare address (a browser without the token gets the 403 page there)."""
        host = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    @property
    def url(self) -> str:
        """The address to open: with the token (the browser keeps it in a cookie)."""
        return f"{self.address}/?token={self.token}"

    def sender(self, client_id: int | None) -> str:
        """Who a browser's action comes from (viser's client id), as the daemon's log names
        it."""
        return self.browsers.sender(client_id)

    def _camera(self, wide: bool = False) -> None:
        """The first view: the figure from the front right; `wide`: the figure and a clip's
        person beside it (`MocapPanel`'s default offset), from further away."""
        h = self.figure.height
        look = np.array([0.12 * h, 0.3 * h if wide else 0.0, 0.42 * h])
        eye = np.array([0.83 * h, -0.85 * h, 0.2 * h]) * (1.7 if wide else 1.0)
        cam = self.server.initial_camera
        cam.position = tuple(float(x) for x in look + eye)
        cam.look_at = tuple(float(x) for x in look)
        cam.up = (0.0, 0.0, 1.0)

    def _panel(self, save_to: str | None, mocap: Mocap | None) -> Drawing:
        """The panel's folders, top to bottom; the drawing that fills its status line."""
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"**robotd studio** — {self.robot.name}  \n"
                         f"figure: {self.figure.source}")
        if not self.control:
            gui.add_markdown("*read-only*: this studio draws the daemon and sends it nothing "
                             "(start it with `--control` to drag targets and teach)")
        info = gui.add_markdown("starting …")
        live = LivePanel(gui, self.source, self.drags, self._rebind)
        timeline = Timeline(gui, self.playback)
        if mocap is not None:
            self.mocap = MocapPanel(gui, self.server, mocap, self.figure.height,
                                    self.editor.load)
        if self.spec is not None:
            self.editor.panel(gui, save_to)
            if isinstance(self.source, Attached):
                self.teaching.panel(gui, self.editor)
        self.messages.handle = gui.add_markdown("")
        return Drawing(self.scene, self.source, timeline, info, control=self.control,
                       on_drag=self.drags.on_drag, ghost=lambda: live.ghost,
                       person=None if self.mocap is None else self.mocap.draw)

    def _rebind(self) -> None:
        self.drawing.rebind()

    # --- what the panel does, for a program -----------------------------------------------------
    @property
    def spec(self) -> ChoreographySpec | None:
        """The choreography being authored (None: none)."""
        return self.editor.spec

    @spec.setter
    def spec(self, spec: ChoreographySpec | None) -> None:
        self.editor.spec = spec

    @property
    def message(self) -> str:
        """The last line said in the panel."""
        return self.messages.message

    @property
    def follow(self) -> float:
        """Seconds over which a drag's target is reached."""
        return self.drags.follow

    @follow.setter
    def follow(self, seconds: float) -> None:
        self.drags.follow = seconds

    def capture(self, t: float) -> list[str]:
        """Keyframes at `t` of every authored track at its live target (`KeyframeEditor`)."""
        return self.editor.capture(t)

    def capture_pose(self, t: float) -> list[str]:
        """Keyframes at `t` of every authored track holding the servos' present pose."""
        return self.editor.capture_pose(t)

    def save(self, path: str | Path) -> Path:
        """Write the authored choreography (checked by loading it as generate would)."""
        return self.editor.save(path)

    def teach(self, joints: Sequence[str], by: str | None = None) -> dict:
        """Attached with control: torque off on `joints` (`Teaching.teach`): its reply."""
        return self.teaching.teach(joints, by=by)

    def end_teach(self, by: str | None = None) -> dict:
        """Attached with control: torque back on where the taught joints were left."""
        return self.teaching.end_teach(by=by)

    def drag(self, h: Handle, position: np.ndarray, rotation: np.ndarray | None,
             by: str | None = None) -> Future:
        """A gizmo of `h` moved to `position` / `rotation` (world): its target goes there."""
        return self.drags.drag(h, position, rotation, by=by)

    # --- drawing ------------------------------------------------------------------------------
    def _draw_loop(self) -> None:
        period = 1.0 / LIMITS.studio_scene_hz
        while not self._stop.wait(period):
            try:
                self.draw_once()
            except Exception:  # noqa: BLE001 - the page stays up; the error is logged
                log.exception("studio: drawing failed")
                time.sleep(1.0)

    def draw_once(self) -> View | None:
        """Draw the newest View if it is new (the drawing thread; tests call it too)."""
        return self.drawing.draw_once()

    def close(self) -> None:
        """Stop drawing, the source and the server."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.source.stop()
        with contextlib.suppress(Exception):
            self.server.stop()
