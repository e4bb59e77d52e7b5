"""The studio panel's "Motion capture" folder (`robotd studio CONFIG --mocap CLIP.bvh`): the clip,
its scaled person drawn beside the robot on the clip's own timeline, the retarget options and
the "Retarget" button, whose result becomes the studio's choreography (edited and saved in the
Keyframes folder like any other).

Until the clip is retargeted the person plays alone over the segment [start, end] (looping, at
`speed`), and the "clip t" slider scrubs it. Once retargeted, "follow the robot's time" (ticked
then) poses the person at the clip time the robot's choreography shows now (the plan's lead-in,
its pauses for weight shifts and its lead-out hold the person still); scrubbing or playing the
clip unticks it. The retargeter runs in a worker thread: the page stays live, the status line
says what it is doing and then the report's summary.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable

import viser

from robotd.choreography.schema import ChoreographySpec
from robotd.core.errors import UserError
from robotd.studio import keyframes
from robotd.studio.live import View
from robotd.studio.mocap import Mocap, MocapOptions, Retargeted, Skeleton
from robotd.studio.person import PersonFigure

log = logging.getLogger("robotd.studio")


class MocapPanel:
    """The folder over `mocap` and its person in `server`'s scene (sized for a robot `height` m
    tall); `load(spec)` makes a retargeted choreography the studio's (`KeyframeEditor.load`)."""

    def __init__(self, gui: viser.GuiApi, server: viser.ViserServer, mocap: Mocap,
                 height: float, load: Callable[[ChoreographySpec], None]):
        self.mocap = mocap
        self.load = load
        self.skeleton: Skeleton = mocap.skeleton(mocap.options)
        self.result: Retargeted | None = None
        self.figure = PersonFigure(server, len(self.skeleton.bones),
                                   self.skeleton.points.shape[1], height)
        self.line = ""  # the status line's text
        self._t = mocap.options.start  # the clip time shown [s]
        self._playing = True
        self._clock: float | None = None  # wall time the playing started from (None: not yet)
        self._from = self._t
        self._shown: float | None = None  # the slider's value as set here (not by a browser)
        self._drawn: tuple | None = None
        self._lock = threading.Lock()
        self._worker: threading.Thread | None = None
        self._widgets(gui, height)

    def _widgets(self, gui: viser.GuiApi, height: float) -> None:
        info, o = self.mocap.info, self.mocap.options
        with gui.add_folder("Motion capture"):
            gui.add_markdown(f"**{info.name}**: {info.duration:.2f} s, {info.frames} frames at "
                             f"{info.rate:g} Hz  \njoints by {info.skeleton_map}; scaled by "
                             f"{info.scale:.4g} m per clip unit")
            self.show_box = gui.add_checkbox("show the person", True)
            self.beside = gui.add_slider("person beside the robot (m)", 0.0,
                                         round(2.0 * height, 2), 0.01, round(0.8 * height, 2),
                                         hint="sideways, to the robot's right; 0: over it")
            gui.add_button("play / pause the clip").on_click(lambda _: self.play(
                not self._playing))
            self.clip_slider = gui.add_slider("clip t (s)", 0.0, round(info.duration, 3), 0.01,
                                              round(self._t, 3))
            self.clip_slider.on_update(self._scrubbed)
            self.follow_box = gui.add_checkbox(
                "follow the robot's time", False, disabled=True,
                hint="once retargeted: the person at the clip time the robot's choreography "
                     "shows")
            self.start_in = gui.add_number("start (s)", o.start, min=0.0, step=0.01)
            self.end_in = gui.add_number("end (s)", info.duration if o.end is None else o.end,
                                         min=0.0, step=0.01)
            self.speed_in = gui.add_number("speed (×)", o.speed, min=0.05, max=20.0, step=0.05)
            self.mode = gui.add_dropdown("retarget", ("planned", "kinematic"),
                                         initial_value="kinematic" if o.kinematic else "planned",
                                         hint="kinematic: the person's own CoM, no planning")
            self.mirror_box = gui.add_checkbox("mirror (left ↔ right)", o.mirror)
            self.solve_box = gui.add_checkbox("run the solver for the report", o.solve)
            for widget in (self.start_in, self.mirror_box):
                widget.on_update(lambda _: self._reshaped())
            self.retarget_btn = gui.add_button("Retarget")
            self.retarget_btn.on_click(lambda _: self.retarget())
            self.status = gui.add_markdown("")
        self._say("not retargeted yet: the person plays alone over the segment")

    # --- the options ------------------------------------------------------------------------
    def options(self) -> MocapOptions:
        """The retarget options the panel shows now."""
        return MocapOptions(start=float(self.start_in.value), end=float(self.end_in.value),
                            speed=float(self.speed_in.value),
                            kinematic=self.mode.value == "kinematic",
                            mirror=bool(self.mirror_box.value), solve=bool(self.solve_box.value))

    def _reshaped(self) -> None:
        """A new start or mirror: the person placed again as the retargeter will place it."""
        try:
            self.skeleton = self.mocap.skeleton(self.options())
        except UserError as exc:
            self._say(" ".join(exc.lines))
            return
        self._t = self._from = float(self.start_in.value)
        self._clock = None

    def _say(self, line: str) -> None:
        self.line = line
        with contextlib.suppress(Exception):  # the panel may be gone (closing)
            self.status.content = line

    # --- the clip's timeline ----------------------------------------------------------------
    @property
    def t(self) -> float:
        """The clip time shown [s]."""
        return self._t

    @property
    def playing(self) -> bool:
        """Whether the clip plays on its own timeline."""
        return self._playing

    def play(self, playing: bool) -> None:
        """Play (or pause) the clip on its own timeline (no longer following the robot)."""
        self._playing = playing
        self._clock = None
        self._from = self._t
        if playing:
            self.follow_box.value = False

    def scrub(self, t: float) -> None:
        """Show the person at clip time `t` (paused there; no longer following the robot)."""
        self._playing = False
        self._t = min(max(float(t), 0.0), self.skeleton.duration)
        self.follow_box.value = False

    def _scrubbed(self, event: viser.GuiEvent) -> None:
        value = float(self.clip_slider.value)
        if event.client is None and self._shown is not None and abs(value - self._shown) < 1e-6:
            return  # the slider moved here, by the timeline
        self.scrub(value)

    def clip_time(self, view: View | None) -> float:
        """The clip time to show now: the robot's (following it), the playing clip's, or where
        it was scrubbed to."""
        res = self.result
        if res is not None and self.follow_box.value and view is not None:
            self._t = res.clip_time(view.t)
        elif self._playing:
            self._t = self._advance()
        else:
            return self._t
        self._shown = round(self._t, 3)
        with contextlib.suppress(Exception):
            self.clip_slider.value = self._shown
        return self._t

    def _advance(self) -> float:
        """The playing clip's time: from where it started, at `speed`, looping over the
        segment."""
        now = time.monotonic()
        start = min(max(float(self.start_in.value), 0.0), self.skeleton.duration)
        end = min(max(float(self.end_in.value), start), self.skeleton.duration)
        if self._clock is None:
            self._clock, self._from = now, min(max(self._t, start), end)
        t = self._from + (now - self._clock) * max(float(self.speed_in.value), 0.0)
        if t > end or t < start:
            self._clock, self._from, t = now, start, start
        return t

    def draw(self, view: View | None) -> None:
        """Pose the person for the clip time now (the drawing thread, every frame it draws;
        `view`: the robot's View drawn last)."""
        t = self.clip_time(view)
        sk = self.skeleton
        key = (t, id(sk), bool(self.show_box.value), float(self.beside.value))
        if key == self._drawn:
            return
        self._drawn = key
        self.figure.draw(sk.segments(t), sk.at(t), self.offset(),
                         bool(self.show_box.value), f"{self.mocap.info.name}  t = {t:.2f} s")

    def offset(self) -> tuple[float, float, float]:
        """Where the person's ground frame is in the robot's: "beside" m to the robot's right
        (the screen's left, away from the panel)."""
        return (0.0, -float(self.beside.value), 0.0)

    # --- retargeting ------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """Whether the retargeter is running."""
        return self._worker is not None and self._worker.is_alive()

    def retarget(self, options: MocapOptions | None = None) -> threading.Thread | None:
        """Retarget the clip with `options` (default: the panel's) in a worker thread (the
        "Retarget" button); None while one runs already."""
        with self._lock:
            if self.busy:
                self._say("retargeting already: wait for it")
                return None
            opts = options or self.options()
            self.retarget_btn.disabled = True
            self._worker = threading.Thread(target=self._work, args=(opts,),
                                            name="studio-retarget", daemon=True)
            self._worker.start()
            return self._worker

    def _work(self, options: MocapOptions) -> None:
        t0 = time.monotonic()
        try:
            result = self.mocap.retarget(options, lambda line: self._say(f"retargeting: {line}"))
            self._say("retargeting: loading the choreography …")
            self.load(keyframes.spec_from_text(result.text))
        except UserError as exc:
            self._say("not retargeted: " + " ".join(exc.lines))
            return
        except Exception as exc:  # noqa: BLE001 - the page stays up; the error is logged
            log.exception("studio: retargeting failed")
            self._say(f"not retargeted: {type(exc).__name__}: {exc}")
            return
        finally:
            self.retarget_btn.disabled = False
        if options.mirror != self.options().mirror or options.start != self.options().start:
            self.skeleton = self.mocap.skeleton(options)  # (the options it was retargeted with)
        self.result = result
        self.follow_box.disabled = False
        self.follow_box.value = True
        self._say("  \n".join([f"**retargeted** in {time.monotonic() - t0:.1f} s: "
                               f"`{result.name}`, {result.duration:.2f} s, now the studio's "
                               "choreography (edit it under Keyframes, save it there)",
                               *result.summary]))
