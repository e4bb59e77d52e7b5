"""Property: whatever the targets (far, fast, absolute or relative, from a file or live, of any
priority) on every shipped robot at 50–500 Hz, on time or with late ticks (a loop held up by a
busy machine steps over the time that passed), every integrated tick is valid, every active
contact frame stays within 0.5 mm of where it was placed and the integrator's clamp never acts
on a contact's chain."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.motion.motion import base_frame
from robotd.solver import SolverParams
from tests.conftest import CONFIGS
from tests.support.strict import LiveTarget, assert_strict, run, write_choreography

ROBOTS = sorted(p.name for p in CONFIGS.glob("*.yaml"))


@functools.cache
def robot(name: str):
    return load_robot(CONFIGS / name)


@functools.cache
def parts(name: str) -> tuple[str, ...]:
    """What a target may move on this robot: the CoM, the base and the hands of a robot that
    stands; the config's own frames (its tool) of a bolted-down one."""
    r = robot(name)
    if r.fixed_base:
        return tuple(r.config.frames)
    return ("com", "l_hand", "r_hand", "base")


@functools.cache
def start(name: str) -> dict[str, np.ndarray]:
    """Where the CoM, the base and each part are at the start pose (world)."""
    r = robot(name)
    data = r.model.createData()
    pin.framesForwardKinematics(r.model, data, r.q0)
    out = {"com": pin.centerOfMass(r.model, data, r.q0)}
    for part in parts(name):
        if part not in ("com", "base"):
            out[part] = data.oMf[r.frame_id(part)].translation.copy()
    out["base"] = data.oMf[base_frame(r)].translation.copy()
    return out


@st.composite
def targets(draw):
    name = draw(st.sampled_from(ROBOTS))
    part = draw(st.sampled_from(parts(name)))
    reach = draw(st.floats(0.03, 0.3))
    angle = draw(st.floats(0.0, 2 * np.pi))
    up = draw(st.floats(-0.1, 0.1)) if part != "com" else 0.0
    offset = [reach * float(np.cos(angle)), reach * float(np.sin(angle)), up]
    case = dict(robot=name, part=part, offset=offset,
                rate=draw(st.integers(50, 500)),
                duration=draw(st.sampled_from([0.1, 0.2, 0.4])),
                absolute=draw(st.booleans()),
                live=draw(st.booleans()),
                high=part != "com" and draw(st.booleans()),
                # each tick's step in periods, in turn (empty: every tick on time), a late
                # tick's step at most 20 ms (the slowest rate's own period)
                late=tuple(draw(st.lists(st.sampled_from([1.0, 1.0, 1.5, 2.0, 3.0, 5.0]),
                                         max_size=5))))
    case["late"] = tuple(min(k, max(1.0, 0.02 * case["rate"])) for k in case["late"])
    return case


def _track(case: dict, frame: str) -> tuple[str, dict, list[float], list[float]]:
    """The track's spec, its value at rest and its target, in its own coordinates."""
    part, offset = case["part"], case["offset"]
    kind = "com_xy" if part == "com" else "position"
    dim = 2 if kind == "com_xy" else 3
    origin = start(case["robot"])[part][:dim] if case["absolute"] else np.zeros(dim)
    rest = [float(x) for x in origin]
    goal = [float(x) for x in origin + np.array(offset[:dim])]
    spec = {"kind": kind, "values": "absolute" if case["absolute"] else "relative",
            "priority": "high" if case["high"] else "low"}
    if kind == "position":
        spec["target"] = frame
    return kind, spec, rest, goal


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(case=targets())
def test_every_integrated_tick_keeps_the_strict_constraints(case, tmp_path_factory):
    r = robot(case["robot"])
    frame = {"base": r.model.frames[base_frame(r)].name}.get(case["part"], case["part"])
    kind, spec, rest, goal = _track(case, frame)
    d = case["duration"]
    live = []
    if case["live"]:
        spec["keyframes"] = [[0.0, rest]]
        live = [LiveTarget(0.02, "part", goal, d)]
    else:
        spec["keyframes"] = [[0.0, rest], [d, goal], [2 * d, rest]]
    path = write_choreography(tmp_path_factory.mktemp("c") / "case.yaml", {"part": spec},
                              hold=0.15)
    choreo = load_choreography(path, r)
    params = SolverParams.from_robot(r, case["rate"])
    audit = run(r, choreo, params, duration=min(2 * d + 0.15, 0.6) if not live else
                min(d + 0.2, 0.6), live=live, late=case["late"])
    assert_strict(audit, str(case))
