"""`robotd studio CONFIG --mocap CLIP.bvh`: the clip's person, scaled to the robot, drawn beside
it on the clip's timeline, retargeted from the panel into the studio's choreography, edited and
saved; in a real headless Chromium (the studio opened through the command line's own parser and
wiring, in this process, so the test reads viser's scene state). A bad clip or option is one
line and exit status 2, as `robotd retarget`'s."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("bvhio")

from robotd.choreography import load_choreography  # noqa: E402
from tests.conftest import CONFIGS, free_port, run_robotd  # noqa: E402
from tests.support.bvh_clips import lift_left, write_clip  # noqa: E402
from tests.support.studio import (  # noqa: E402
    HANG,
    click,
    leave,
    patiently,
    screenshot,
    wait_for_figure,
)

CONFIG = str(CONFIGS / "op3.yaml")


def _lift_and_raise(t: float) -> dict:
    """The left foot lifted (1.0 to 1.8 s) while the left arm rises all along: every clip time
    its own pose."""
    return {**lift_left(t), "LeftShoulder": (0.0, 0.0, 30.0 * t)}


def _open(*args: str):  # noqa: ANN202 - a Studio
    """`robotd studio ARGS…` as the command line builds it (its parser, the retarget layer's
    clip for --mocap), serving in this process."""
    from robotd.apps.cli import build_parser
    from robotd.retarget import command
    from robotd.studio import run

    ns = build_parser().parse_args(["studio", *args])
    return run.open_studio(run.studio_args(ns), command.studio_mocap(ns))


def _wait(what: str, ok, timeout: float = HANG) -> None:
    t0 = time.monotonic()
    while not ok():
        assert time.monotonic() - t0 < timeout, f"never: {what}"
        time.sleep(0.2)


def _clip_slider_to_end(driver, duration: float) -> None:
    """The "clip t" slider moved to the clip's end in the page (its thumb focused, End)."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    def thumb():  # noqa: ANN202 - a WebElement
        for el in driver.find_elements("css selector", "[role=slider], input[type=range]"):
            top = el.get_attribute("aria-valuemax") or el.get_attribute("max") or "nan"
            if float(top) == pytest.approx(duration, abs=1e-3):
                return el
        return None

    _wait("the clip's slider in the page", lambda: patiently(thumb) is not None)
    el = patiently(thumb)
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", el)
    patiently(lambda: ActionChains(driver).click(el).send_keys(Keys.END).perform())


def _changed(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a - b).mean(axis=2) > 30).sum())


@pytest.mark.slow
@pytest.mark.browser
def test_the_person_plays_is_retargeted_and_the_result_edited_and_saved(tmp_path, chromium):
    pytest.importorskip("PIL")
    clip = write_clip(tmp_path / "lift.bvh", _lift_and_raise, 2.5)
    save = tmp_path / "lift_studio.yaml"
    studio = _open(CONFIG, "--mocap", str(clip), "--end", "2.2", "--port", str(free_port()),
                   "--rate", "50", "--no-ghost", "--save", str(save))
    driver = chromium
    try:
        panel = studio.mocap
        assert panel is not None and panel.mocap.info.name == "lift.bvh"
        nodes = studio.server.scene._handle_from_node_name  # viser's scene state
        assert {"/mocap/person/bones", "/mocap/person/joints"} <= set(nodes)
        driver.get(studio.url)
        wait_for_figure(driver)
        _wait("the person drawn", lambda: panel.figure.drawn > 3)
        # it plays alone before it is retargeted: the skeleton moves over the segment
        seen = set()
        for _ in range(20):
            time.sleep(0.1)
            seen.add(round(panel.t, 2))
        assert len(seen) > 3 and min(seen) >= 0.0 and max(seen) <= 2.2 + 1e-9, seen
        click(driver, "play / pause the clip")  # paused
        _wait("paused", lambda: not panel.playing)
        time.sleep(0.5)
        paused_t, paused = panel.t, panel.figure.segments.copy()
        time.sleep(0.5)
        assert panel.t == paused_t and np.array_equal(panel.figure.segments, paused)
        # the page's timeline moved to the clip's end: the person drawn there, its own pose
        end = panel.skeleton.duration

        def at_end() -> bool:  # the timeline there, and the person drawn in that pose
            return abs(panel.t - end) < 1e-6 and np.allclose(panel.figure.segments,
                                                             panel.skeleton.segments(end))

        # (a slow browser may deliver the click's own value after the End key's: End again)
        t0 = time.monotonic()
        while not at_end():
            assert time.monotonic() - t0 < HANG, f"never: the person drawn at the clip's end " \
                                                 f"(the clip's time {panel.t} s)"
            _clip_slider_to_end(driver, end)
            deadline = time.monotonic() + 5.0
            while not at_end() and time.monotonic() < deadline:
                time.sleep(0.2)
        assert not np.allclose(panel.figure.segments, paused)  # (a pose of its own)
        # drawn in the page: with nothing else moving (the solver frozen, the clip paused),
        # hiding the person's scene node changes the picture
        studio.source.freeze(True)
        time.sleep(1.5)
        (tmp_path / "person.png").write_bytes(patiently(driver.get_screenshot_as_png))
        shown = screenshot(driver)
        panel.figure.root.visible = False
        hidden = shown
        t0 = time.monotonic()
        while _changed(shown, hidden) < 100 and time.monotonic() - t0 < HANG:
            time.sleep(0.5)
            hidden = screenshot(driver)
        assert _changed(shown, hidden) >= 100, "the person is not in the picture"
        panel.figure.root.visible = True
        studio.source.freeze(False)
        # Retarget, pressed in the page: the worker plans and solves; the page stays live
        click(driver, "Retarget")
        _wait("retargeting started", lambda: panel.busy or panel.result is not None)
        _wait("retargeted", lambda: panel.result is not None, timeout=3 * HANG)
        assert "**retargeted**" in panel.line and "lift-off" in panel.line, panel.line
        assert "min ZMP margin" in panel.line, panel.line  # the solver's report
        # the result is the studio's choreography: its tracks, their gizmos, their keyframes
        spec = studio.spec
        assert spec is not None and {"left_foot", "right_foot", "com"} <= set(spec.tracks)
        _wait("the tracks' gizmos", lambda: {"left_foot", "com"} <= set(studio.scene.gizmo))
        assert any(o.startswith("left_foot[") for o in studio.editor.kf_list.options)
        # the person follows the robot's time now
        assert panel.follow_box.value
        _wait("the person at the robot's clip time", lambda: studio.scene.last is not None and
              abs(panel.t - panel.result.clip_time(studio.scene.last.t)) < 1e-6)
        # edited like any choreography: a drag of the CoM's target, captured into a keyframe
        def com_target():  # noqa: ANN202 - the CoM's Target of the retargeted motion's View
            view = studio.source.view()
            return next((t for t in view.targets if t.name == "com"), None) if view else None

        _wait("the CoM's target", lambda: com_target() is not None)
        h = next(h for h in studio.source.handles if h.name == "com")
        tg = com_target()
        studio.drag(h, tg.position + np.array([0.0, 0.005, 0.0]), None).result(timeout=HANG)
        names = studio.capture(1.234)
        assert {"left_foot", "com"} <= set(names)
        # saved from the page: a choreography the loader (generate's) takes, with the edit
        click(driver, "save choreography YAML")
        _wait("saved", lambda: save.exists() and "saved" in studio.message)
        ch = load_choreography(save, studio.robot)
        assert {"left_foot", "right_foot", "com"} <= {tr.name for tr in ch.tracks}
        assert {e.contact for e in ch.events} == {"l_foot"}
        saved = studio.editor.spec.tracks["com"].keyframes
        assert any(abs(t - 1.234) < 1e-9 for t, _ in saved)
    finally:
        leave(driver)
        studio.close()


@pytest.mark.slow
def test_the_panel_takes_the_command_lines_options_and_retargets_in_the_background(tmp_path):
    """Server side (no browser): the panel starts from the command line's options, the person is
    drawn where the clip puts it, beside the robot; a retarget runs in its worker thread and its
    result is the studio's choreography; options the clip cannot take are said in one line."""
    clip = write_clip(tmp_path / "lift.bvh", _lift_and_raise, 2.5)
    studio = _open(CONFIG, "--mocap", str(clip), "--start", "0.5", "--end", "2.2", "--kinematic",
                   "--port", str(free_port()), "--rate", "50", "--no-ghost")
    try:
        panel = studio.mocap
        assert panel is not None
        o = panel.options()
        assert (o.start, o.end, o.speed, o.kinematic, o.mirror) == (0.5, 2.2, 1.0, True, False)
        panel.scrub(1.4)
        _wait("the person drawn at 1.4 s", lambda: np.allclose(panel.figure.segments,
                                                               panel.skeleton.segments(1.4)))
        assert np.allclose(panel.figure.root.position, (0.0, -panel.beside.value, 0.0))
        assert panel.beside.value > 0 and panel.figure.root.visible
        # placed from the segment's start: its first frame's feet about the origin
        feet = [panel.skeleton.names.index(n) for n in ("LeftAnkle", "LeftToe", "RightAnkle",
                                                        "RightToe")]
        assert np.allclose(panel.skeleton.at(0.5)[feet, :2].mean(axis=0), 0.0, atol=1e-9)
        panel.solve_box.value = False
        worker = panel.retarget()
        assert worker is not None
        worker.join(HANG)
        assert panel.result is not None, panel.line
        assert "**retargeted**" in panel.line and "min ZMP margin" not in panel.line
        assert panel.result.clip_time(0.0) == pytest.approx(0.5, abs=1e-3)
        assert studio.spec is not None and "left_foot" in studio.spec.tracks
        out = studio.save(tmp_path / "out.yaml")
        assert {"left_foot", "com"} <= {tr.name for tr in
                                        load_choreography(out, studio.robot).tracks}
        panel.end_in.value = 0.25  # before the start
        worker = panel.retarget()
        assert worker is not None
        worker.join(HANG)
        assert panel.line.startswith("not retargeted: --end: not after --start"), panel.line
    finally:
        studio.close()


@pytest.mark.slow
def test_bad_clips_and_options_are_one_line_and_exit_2(tmp_path):
    good = write_clip(tmp_path / "lift.bvh", lift_left, 1.0)
    bad = tmp_path / "cut.bvh"
    bad.write_text("\n".join(good.read_text().splitlines()[:-3]) + "\n")  # frames missing
    port = str(free_port())
    for args, want in (
            (("--mocap", str(bad)), "cut.bvh:"),
            (("--mocap", str(tmp_path / "none.bvh")), "none.bvh"),
            (("--mocap", str(good), "--start", "5"), "--start: after the clip's end"),
            (("--mocap", str(good), "--end", "0"), "--end: not after --start"),
            (("--mocap", str(good), "--speed", "50"), "--speed: out of range"),
            (("--end", "1.0",), "--end: only with --mocap"),
            (("--mirror",), "--mirror: only with --mocap")):
        res = run_robotd("studio", CONFIG, *args, "--port", port, timeout=HANG)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and want in lines[0], (args, res.stderr)
    res = run_robotd("studio", "--attach", str(tmp_path / "no.sock"), "--mocap", str(good),
                     timeout=HANG)
    assert res.returncode == 2 and "--mocap: not with --attach" in res.stderr, res.stderr
