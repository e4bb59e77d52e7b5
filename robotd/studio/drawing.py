"""Drawing the studio: the source's newest View (or the timeline's tick while a recording
plays) moved into the scene, the panel's status line, and a motion capture clip's person
(posed every frame, at the time it shows)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import viser

from robotd.studio.live import Handle, View
from robotd.studio.scene import Scene, check_words
from robotd.studio.source import Source
from robotd.studio.timeline import Timeline

_NO_HANDLES: list[Handle] = []  # a read-only studio's gizmos: none


class Drawing:
    """Draws `source` (its gizmos only with `control`, bound to `on_drag`) in `scene`, and its
    status in `info`; `ghost()`: whether the kinematic-only ghost is drawn; `person(view)`
    poses a clip's person every frame (`view`: the View drawn last)."""

    def __init__(self, scene: Scene, source: Source, timeline: Timeline,
                 info: viser.GuiMarkdownHandle, *, control: bool, on_drag: Callable[..., None],
                 ghost: Callable[[], bool],
                 person: Callable[[View | None], None] | None = None):
        self.scene = scene
        self.source = source
        self.timeline = timeline
        self.info = info
        self.control = control
        self.on_drag = on_drag
        self.ghost = ghost
        self.person = person
        self._drawn_views = -1
        self._bound_handles: list[Handle] | None = None

    def rebind(self) -> None:
        """Bind the gizmos again at the next drawing (the source's motion was rebuilt)."""
        self._bound_handles = None

    def draw_once(self) -> View | None:
        """Draw the newest View if it is new, and the person (the drawing thread; tests call it
        too)."""
        view = self._draw_view()
        if self.person is not None:
            self.person(self.scene.last)
        return view

    def _draw_view(self) -> View | None:
        hs = self.source.handles if self.control else _NO_HANDLES
        if hs is not self._bound_handles:
            self.scene.gizmos(hs, self.on_drag)
            self._bound_handles = hs
        view = self.timeline.view()
        if view is None:
            n = self.source.views
            if n == self._drawn_views:
                return None
            self._drawn_views = n
            view = self.source.view()
            if view is None:
                return None
            if not self.ghost():
                view = dataclasses.replace(view, ghost=None)
        else:
            self._drawn_views = -1
        self.scene.draw(view)
        self._info(view)
        return view

    def _info(self, view: View) -> None:
        words = [f"**{view.label}** t = {view.t:.2f} s"]
        if view.realtime is not None:
            words.append(f"({view.realtime:.2f}× real time)")
        words.append("✔ valid" if view.valid else "✘ **invalid**")
        words += check_words(view, "checks failed: ")
        self.info.content = "  \n".join([" ".join(words[:2]), " · ".join(words[2:])])
