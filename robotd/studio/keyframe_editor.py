"""The studio panel's "Keyframes" folder: the choreography being authored, keyframes captured
from the live targets (or a pose taught by hand), moved, deleted, run and saved."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser

from robotd.choreography.schema import ChoreographySpec
from robotd.core.errors import UserError
from robotd.model.robot import Robot
from robotd.studio import keyframes
from robotd.studio.live import LiveSolver, View
from robotd.studio.messages import Messages, button
from robotd.studio.source import Source


class KeyframeEditor:
    """The authored `spec` (None: nothing is authored, no folder) of `robot`, captured from
    `source`; `rebind`: the drawing binds the gizmos again (the keyframes were run)."""

    def __init__(self, robot: Robot, source: Source, spec: ChoreographySpec | None,
                 messages: Messages, rebind: Callable[[], None]):
        self.robot = robot
        self.source = source
        self.spec = spec
        self.messages = messages
        self.rebind = rebind

    def panel(self, gui: viser.GuiApi, save_to: str | None) -> None:
        """The folder (only with a spec)."""
        assert self.spec is not None
        with gui.add_folder("Keyframes"):
            self.cap_t = gui.add_number("capture at t (s)", self._next_time(), min=0.0,
                                        step=0.1)
            button(gui, "capture the current targets", self.capture_button)
            self.kf_list = gui.add_dropdown("keyframe", self._options())
            self.kf_time = gui.add_number("its time (s)", 0.0, min=0.0, step=0.1)
            self.kf_list.on_update(lambda _: self._selected())
            button(gui, "set its time", self._move)
            button(gui, "delete it", self._delete)
            button(gui, "run the keyframes (from t = 0)", self._run)
            self.save_path = gui.add_text("file", save_to or "studio.yaml")
            button(gui, "save choreography YAML", self._save)

    def _next_time(self) -> float:
        assert self.spec is not None
        rows = keyframes.keyframe_list(self.spec)
        return round(rows[-1][2] + 1.0, 3) if rows else 0.0

    def _options(self) -> list[str]:
        assert self.spec is not None
        rows = keyframes.keyframe_list(self.spec)
        return [f"{name}[{i}] @ {t:g} s" for name, i, t in rows] or ["(none)"]

    def _key(self) -> tuple[str, int] | None:
        text = self.kf_list.value
        if "[" not in text:
            return None
        name, _, rest = text.rpartition("[")
        return name, int(rest.split("]")[0])

    def _refresh(self) -> None:
        self.kf_list.options = self._options()

    def _selected(self) -> None:
        key = self._key()
        if key is not None and self.spec is not None:
            self.kf_time.value = float(self.spec.tracks[key[0]].keyframes[key[1]][0])

    def capture(self, t: float) -> list[str]:
        """Keyframes at `t` of every authored track at its live target (the panel's button):
        the studio's own motion's, or attached, the daemon's targets in its stream."""
        if self.spec is None:
            raise UserError("capture: no choreography is being authored")
        if isinstance(self.source, LiveSolver):
            self.spec, names = keyframes.capture(self.spec, self.source.motion, t)
        else:
            view = self._live_view()
            values = {tg.name: np.array(tg.value, dtype=float) for tg in view.targets}
            self.spec, names = keyframes.capture_values(self.spec, values, t)
        self._refresh()
        return names

    def capture_pose(self, t: float) -> list[str]:
        """Keyframes at `t` of every authored track holding the servos' present pose (teach by
        hand, attached): the tracks' values at the present angles (on the planned base)."""
        if self.spec is None:
            raise UserError("capture: no choreography is being authored")
        present = self._live_view().present
        if present is None:
            raise UserError("capture: the daemon sent no present angles yet (attach to a "
                            "daemon: robotd studio --attach SOCKET)")
        self.spec, names = keyframes.capture_pose(self.spec, self.robot, present, t)
        self._refresh()
        return names

    def _live_view(self) -> View:
        view = self.source.view()
        if view is None:
            raise UserError("capture: no state yet")
        return view

    def capture_button(self, pose: bool = False) -> None:
        """The panel's capture buttons: the current targets, or (`pose`) the present pose."""
        with self.messages.said():
            t = float(self.cap_t.value)
            names = self.capture_pose(t) if pose else self.capture(t)
            self.cap_t.value = round(t + 1.0, 3)
            what = "the present pose into " if pose else ""
            self.messages.say(f"captured {what}{', '.join(names) or 'no track'} at t = {t:g} s")

    def _move(self) -> None:
        key = self._key()
        if key is None or self.spec is None:
            return
        with self.messages.said():
            self.spec = keyframes.move_keyframe(self.spec, key[0], key[1], self.kf_time.value)
            self._refresh()
            self.messages.say(f"{key[0]}[{key[1]}] now at {self.kf_time.value:g} s")

    def _delete(self) -> None:
        key = self._key()
        if key is None or self.spec is None:
            return
        with self.messages.said():
            self.spec = keyframes.delete_keyframe(self.spec, *key)
            self._refresh()

    def _run(self) -> None:
        if self.spec is None or not isinstance(self.source, LiveSolver):
            return
        with self.messages.said():
            self.source.replace(keyframes.build(self.spec, self.robot))
            self.rebind()
            self.messages.say("running the keyframes from t = 0")

    def load(self, spec: ChoreographySpec) -> None:
        """Author `spec` from now on (a retargeted clip): checked as `robotd generate` would load
        it, listed, and run from t = 0 on the studio's own solver."""
        choreography = keyframes.build(spec, self.robot)
        self.spec = spec
        if hasattr(self, "kf_list"):  # (the folder is there)
            self._refresh()
            self.cap_t.value = self._next_time()
        if isinstance(self.source, LiveSolver):
            self.source.replace(choreography)
            self.rebind()

    def save(self, path: str | Path) -> Path:
        """Write the authored choreography (checked by loading it as generate would)."""
        if self.spec is None:
            raise UserError("save: no choreography is being authored")
        keyframes.save(self.spec, path, self.robot)
        return Path(path)

    def _save(self) -> None:
        try:
            with self.messages.said():
                path = self.save(self.save_path.value)
                self.messages.say(f"saved {path} (robotd generate CONFIG {path} -o out.npz)")
        except OSError as exc:
            self.messages.say(f"{self.save_path.value}: cannot write ({exc.strerror or exc})")
