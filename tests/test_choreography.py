"""Choreography files: validated like configs; every shipped example loads; generate and plot
end to end."""

from __future__ import annotations

import re

import numpy as np
import pytest

from robotd.choreography import load_choreography
from robotd.core.errors import ConfigError
from robotd.model import load_robot
from tests.conftest import CONFIGS, run_robotd, write_yaml

LINE = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+): (?P<path>\S+): (?P<msg>.+)$")


def problems(tmp_path, robot, data):
    path = write_yaml(tmp_path / "dance.yaml", data)
    with pytest.raises(ConfigError) as info:
        load_choreography(path, robot)
    for line in info.value.lines:
        assert LINE.match(line), line
    return info.value.lines


def one(lines, path, *words):
    assert len(lines) == 1, lines
    assert LINE.match(lines[0])["path"] == path, lines[0]
    for w in words:
        assert w in lines[0], lines[0]


def reach(**track):
    base = {"target": "r_hand", "kind": "position",
            "keyframes": [[0, [0, 0, 0]], [1, [0.05, 0, 0]]]}
    base.update(track)
    return {"tracks": {"hand": base}}


@pytest.mark.parametrize("name", ["op3_reach", "op3_squat", "op3_sway", "op3_unreachable"])
def test_shipped_op3_choreographies_load(op3, name):
    ch = load_choreography(CONFIGS / "choreography" / f"{name}.yaml", op3)
    assert ch.tracks and ch.duration > 0


def test_shipped_human34_choreographies_load():
    robot = load_robot(CONFIGS / "human34.yaml")
    for name in ("human34_reach", "human34_fast_reach"):
        assert load_choreography(CONFIGS / "choreography" / f"{name}.yaml", robot).tracks


def test_unknown_frame(tmp_path, op3):
    one(problems(tmp_path, op3, reach(target="r_hnd")), "tracks.hand.target", "no such frame")


def test_a_posture_keyframe_naming_no_joint_is_one_line(tmp_path, op3):
    data = {"tracks": {"pose": {"kind": "posture", "keyframes": [[0, {}], [1, {}]]}}}
    lines = problems(tmp_path, op3, data)
    assert all("names no joint" in line and "at least one joint" in line for line in lines)
    assert LINE.match(lines[0])["path"] == "tracks.pose.keyframes[0][1]", lines


def test_keyframe_times_must_increase(tmp_path, op3):
    data = reach(keyframes=[[0, [0, 0, 0]], [1, [0, 0, 0]], [0.5, [0, 0, 0]]])
    one(problems(tmp_path, op3, data), "tracks.hand.keyframes[2][0]", "must increase")


def test_value_size_by_kind(tmp_path, op3):
    one(problems(tmp_path, op3, reach(keyframes=[[0, [0, 0]]])), "tracks.hand.keyframes[0][1]",
        "3 finite numbers")
    one(problems(tmp_path, op3, reach(kind="pose", keyframes=[[0, [0, 0, 0]]])),
        "tracks.hand.keyframes[0][1]", "6 finite numbers")


def test_unknown_kind_and_priority(tmp_path, op3):
    lines = problems(tmp_path, op3, reach(kind="wiggle", priority="urgent"))
    assert {LINE.match(x)["path"] for x in lines} == {"tracks.hand.kind", "tracks.hand.priority"}


def test_misspelt_key(tmp_path, op3):
    data = reach()
    data["tracks"]["hand"]["wieght"] = 2
    one(problems(tmp_path, op3, data), "tracks.hand.wieght", "did you mean 'weight'")


def test_posture_joints_and_ranges(tmp_path, op3):
    data = {"tracks": {"p": {"kind": "posture", "priority": "posture", "values": "absolute",
                             "keyframes": [[0, {"l_knee": 0.5, "r_knee": -0.5}],
                                           [1, {"l_knee": 3.0, "r_knee": -0.5}]]}}}
    one(problems(tmp_path, op3, data), "tracks.p.keyframes[1][1].l_knee", "outside the joint's")
    data["tracks"]["p"]["keyframes"][1][1] = {"l_kne": 0.5, "r_knee": -0.5}
    one(problems(tmp_path, op3, data), "tracks.p.keyframes[1][1]", "same joints")


def test_integers_too_wide_are_one_line_not_a_traceback(tmp_path, op3):
    """A keyframe value or posture angle of 10**30 (an integer wider than numpy's int64) is
    refused in one line (it raised TypeError inside numpy.isfinite before)."""
    huge = 10 ** 30
    one(problems(tmp_path, op3, reach(keyframes=[[0, [0, 0, 0]], [1, [huge, 0, 0]]])),
        "tracks.hand.keyframes[1][1]", "finite numbers")
    data = {"tracks": {"p": {"kind": "posture", "priority": "posture", "values": "absolute",
                             "keyframes": [[0, {"l_knee": 0.5}], [1, {"l_knee": huge}]]}}}
    one(problems(tmp_path, op3, data), "tracks.p.keyframes[1][1].l_knee", "outside the joint")


def test_contact_schedule_names_contacts(tmp_path, op3):
    data = reach()
    data["contacts"] = [{"t": 0.5, "contact": "l_hand", "active": False}]
    one(problems(tmp_path, op3, data), "contacts[0].contact", "no such contact")


def test_com_track_takes_no_frame(tmp_path, op3):
    data = {"tracks": {"c": {"kind": "com_xy", "target": "r_hand", "keyframes": [[0, [0, 0]]]}}}
    one(problems(tmp_path, op3, data), "tracks.c.target", "takes no target")


def test_duration_defaults_to_last_keyframe_plus_hold(tmp_path, op3):
    path = write_yaml(tmp_path / "d.yaml", {**reach(), "hold": 0.5})
    assert load_choreography(path, op3).duration == pytest.approx(1.5)


@pytest.mark.slow
def test_generate_and_plot_end_to_end(tmp_path):
    out = tmp_path / "reach.npz"
    res = run_robotd("generate", CONFIGS / "op3.yaml", CONFIGS / "choreography" / "op3_reach.yaml",
                     "-o", out, "--duration", "0.5")
    assert res.returncode == 0, res.stderr
    assert "valid 100/100 ticks" in res.stdout
    with np.load(out) as f:
        d = {k: f[k] for k in f.files}
    T = 100
    shapes = {"t": (T,), "q": (T, 27), "v": (T, 26), "a": (T, 26), "zmp": (T, 2),
              "wrench": (T, 6), "valid": (T,), "corrected": (T,), "goal": (T, 20)}
    for key, shape in shapes.items():
        assert d[key].shape == shape, key
    assert d["polygon"].shape[0] == T and d["polygon"].shape[2] == 2
    assert len(d["joint_names"]) == 20 and d["track_error"].shape == (T, len(d["track_names"]))
    assert np.allclose(np.diff(d["t"]), 0.005)
    plots = tmp_path / "plots"
    res = run_robotd("plot", out, "-o", plots)
    assert res.returncode == 0, res.stderr
    for name in ("zmp.png", "joints.png", "track_errors.png", "force.png", "torques.png"):
        png = plots / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.slow
def test_generate_no_consistency_and_rate(tmp_path):
    out = tmp_path / "fast.npz"
    res = run_robotd("generate", CONFIGS / "human34.yaml",
                     CONFIGS / "choreography" / "human34_fast_reach.yaml", "-o", out,
                     "--no-consistency", "--rate", "100", "--duration", "0.4")
    assert res.returncode == 0, res.stderr
    with np.load(out) as f:
        assert f["t"].shape == (40,) and not f["corrected"].any() and not bool(f["consistency"])


@pytest.mark.slow
def test_generate_user_errors_are_one_line(tmp_path):
    bad = write_yaml(tmp_path / "bad.yaml", reach(target="nowhere"))
    res = run_robotd("generate", CONFIGS / "op3.yaml", bad, "-o", tmp_path / "x.npz")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "tracks.hand.target: no such frame" in res.stderr and "Traceback" not in res.stderr
    res = run_robotd("generate", CONFIGS / "op3.yaml", "missing.yaml", "-o", tmp_path / "x.npz")
    assert res.returncode == 2 and res.stderr.strip() == "missing.yaml: file not found"
    res = run_robotd("plot", tmp_path / "none.npz", "-o", tmp_path)
    assert res.returncode == 2 and "file not found" in res.stderr


# --- "did you mean": every site where a choreography names something -------------------------

def said(lines, path):
    """The single line, checked to name `path`, without its FILE:LINE: prefix."""
    one(lines, path)
    return lines[0].split(": ", 1)[1]


def test_did_you_mean_a_track_frame(tmp_path, op3):
    assert said(problems(tmp_path, op3, reach(target="r_hnd")), "tracks.hand.target") == (
        "tracks.hand.target: no such frame (got 'r_hnd', expected a link or a frame defined in "
        "the robot config; did you mean 'r_hand'?)")


def test_did_you_mean_a_posture_joint(tmp_path, op3):
    data = {"tracks": {"p": {"kind": "posture", "priority": "posture",
                             "keyframes": [[0, {"l_kne": 0.1}], [1, {"l_kne": 0.2}]]}}}
    lines = problems(tmp_path, op3, data)
    assert len(lines) == 2 and all("did you mean 'l_knee'?" in x for x in lines), lines
    assert lines[0].split(": ", 1)[1] == (
        "tracks.p.keyframes[0][1].l_kne: not an actuated joint (got 'l_kne', expected a joint of "
        "the robot; did you mean 'l_knee'?)")


def test_did_you_mean_a_contact(tmp_path, op3):
    data = reach()
    data["contacts"] = [{"t": 0.5, "contact": "l_fot", "active": False}]
    assert said(problems(tmp_path, op3, data), "contacts[0].contact") == (
        "contacts[0].contact: no such contact in the robot config (got 'l_fot', expected one of "
        "l_foot, r_foot; did you mean 'l_foot'?)")


@pytest.mark.parametrize("key,bad,meant", [("kind", "positon", "position"),
                                           ("priority", "hihg", "high"),
                                           ("interpolation", "quintc", "quintic"),
                                           ("values", "absolut", "absolute")])
def test_did_you_mean_an_enumerated_value(tmp_path, op3, key, bad, meant):
    line = said(problems(tmp_path, op3, reach(**{key: bad})), f"tracks.hand.{key}")
    assert line.startswith(f"tracks.hand.{key}: not an allowed value (got {bad!r}, expected one "
                           "of "), line
    assert line.endswith(f"; did you mean {meant!r}?)"), line


def test_a_file_read_for_a_client_is_not_echoed_by_the_suggestion(tmp_path, op3):
    """echo=False (socket `load`): the suggestion names the robot's frame, never the file's
    text."""
    path = write_yaml(tmp_path / "dance.yaml", reach(target="r_hnd"))
    with pytest.raises(ConfigError) as info:
        load_choreography(path, op3, echo=False)
    (line,) = info.value.lines
    assert "r_hnd" not in line and line.endswith("; did you mean 'r_hand'?)"), line
