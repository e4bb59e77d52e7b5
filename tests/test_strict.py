"""Strict constraints in every integrated tick: the contacts kept (soles within 0.5 mm of where
they were placed), the integrator's clamp never acting on a contact's chain, every integrated
tick valid; tracks give way (the high ones last), and a tick nothing can be integrated of holds.
The three cases that once broke this, and targets that can never be physical refused."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from robotd.choreography import load_choreography
from robotd.core.errors import ConfigError, UserError
from robotd.model import load_robot
from robotd.motion.audit import StrictAudit
from robotd.motion.motion import Motion
from robotd.solver import SolverParams
from tests.conftest import CONFIGS, ROOT
from tests.support.strict import assert_strict, run, straight_poppy, write_choreography

DATA = ROOT / "tests" / "data" / "strict"


@functools.cache
def robot(name: str):
    return load_robot(CONFIGS / name)


@pytest.mark.parametrize("bend", [0.02, 0.0])
def test_poppy_punch_at_50_hz_keeps_the_soles(tmp_path, bend):
    """A Poppy whose knees end at straight legs, standing nearly (or fully) straight, 50 Hz,
    the right hand 15 cm forward and 5 cm up in 0.2 s and back by 0.4 s: the knees reach their
    range (once the clamp acted on them and moved the soles), the soles stay put."""
    poppy = load_robot(straight_poppy(CONFIGS / "poppy_humanoid.yaml", tmp_path / "p.yaml",
                                      bend, 50))
    params = SolverParams.from_robot(poppy)
    audit = run(poppy, load_choreography(DATA / "poppy_punch_50hz.yaml", poppy), params)
    assert_strict(audit, f"poppy punch 50 Hz, bend {bend}")
    assert audit.held <= audit.ticks // 5, audit.lines()


def test_shipped_poppy_punch_at_50_hz_keeps_the_soles():
    poppy = robot("poppy_humanoid.yaml")
    audit = run(poppy, load_choreography(DATA / "poppy_punch_50hz.yaml", poppy),
                SolverParams.from_robot(poppy, 50))
    assert_strict(audit, "poppy punch 50 Hz")
    assert audit.held == 0, audit.lines()


def test_poppy_two_hand_punch_at_200_hz_keeps_the_soles():
    poppy = robot("poppy_humanoid.yaml")
    params = SolverParams.from_robot(poppy, 200)
    audit = run(poppy, load_choreography(DATA / "poppy_two_hands.yaml", poppy), params)
    assert_strict(audit, "poppy two hands 200 Hz")
    assert audit.held <= audit.ticks // 4, audit.lines()


@pytest.mark.parametrize("config,choreography,rate", [
    ("op3.yaml", "op3_sway.yaml", 500), ("op3.yaml", "op3_reach.yaml", 200),
    ("poppy_humanoid.yaml", "poppy_reach.yaml", 100), ("op3.yaml", "op3_fast_rock.yaml", 200)])
def test_late_ticks_keep_the_soles_and_never_hold(config, choreography, rate):
    """A loop held up by a busy machine steps over the time that passed (1–4 periods, as the
    daemon does after an overrun): the contact rows take that step's own gains, so the soles
    stay put and the motion goes on (with the period's gains a step of two periods or more
    overshoots: the sole's velocity grows tick by tick, the check fails and the plan holds)."""
    r = robot(config)
    path = CONFIGS / "choreography" / choreography
    late = np.random.default_rng(7).choice([1.0, 1.0, 1.0, 1.3, 2.0, 2.7, 4.0], 400)
    params = SolverParams.from_robot(r, rate)
    audit = run(r, load_choreography(path, r), params, late=late.tolist())
    assert_strict(audit, f"{choreography} at {rate} Hz, late ticks")
    assert audit.held == 0, audit.lines()


def test_op3_far_com_target_relative_every_tick_valid():
    """com_xy from [0, 0] to [0.3, 0] over 1 s (relative): held inside the support, every tick
    integrated is valid."""
    op3 = robot("op3.yaml")
    params = SolverParams.from_robot(op3)
    audit = run(op3, load_choreography(DATA / "op3_com_far.yaml", op3), params)
    assert_strict(audit, "op3 com 0.3 m")
    assert audit.min_zmp_margin >= 0.0
    assert "com" in audit.gave_way, audit.lines()


@pytest.mark.parametrize("name", ["op3_com_high_absolute.yaml", "op3_com_high_27cm.yaml"])
def test_high_com_target_outside_the_support_is_refused_at_load(name):
    op3 = robot("op3.yaml")
    with pytest.raises(ConfigError) as err:
        load_choreography(DATA / name, op3)
    lines = str(err.value).strip().splitlines()
    assert len(lines) == 1, lines
    assert "high-priority CoM target outside the support polygon" in lines[0]
    assert "tracks.com.keyframes" in lines[0] and name in lines[0]


def test_high_com_target_outside_the_support_is_refused_live(tmp_path):
    op3 = robot("op3.yaml")
    path = write_choreography(tmp_path / "still.yaml", {"com": {
        "kind": "com_xy", "priority": "high", "keyframes": [[0.0, [0.0, 0.0]]]}})
    motion = Motion(op3, load_choreography(path, op3), SolverParams.from_robot(op3))
    with pytest.raises(UserError) as err:
        motion.set_target("com", [0.27, 0.0], 1.0)
    assert "outside the soles" in str(err.value) and "\n" not in str(err.value)
    change = motion.set_target("com", [0.01, 0.0], 1.0)  # over the soles: accepted
    assert change.to == [0.01, 0.0]


@pytest.mark.parametrize("rate", [50, 200])
def test_a_fast_high_priority_punch_gives_way_and_stays_valid(rate):
    """A high-priority hand thrown 30 cm in 0.1 s: physics cannot follow it exactly, so in
    some ticks it loses its strictness (`demoted`: solved as a track beneath the contacts, the
    ranges and the correction), never the contacts, and every tick integrated is valid."""
    poppy = robot("poppy_humanoid.yaml")
    motion = Motion(poppy, load_choreography(DATA / "poppy_high_punch.yaml", poppy),
                    SolverParams.from_robot(poppy, rate))
    audit, demoted = StrictAudit(), 0
    for _ in range(int(0.5 * rate)):
        tick = motion.step()
        audit.add(motion, tick)
        demoted += tick.solution.demoted
    assert_strict(audit, f"fast high punch at {rate} Hz")
    assert demoted > 0 and audit.gave_way.get("hand", 0) >= demoted, audit.lines()


def test_a_held_tick_is_not_integrated_and_said_once(caplog):
    """When no try keeps the strict constraints, the tick holds: zero acceleration, the pose
    kept, the motion at rest, one warning. (A knee thrown at its straight bound far faster than
    any acceleration can stop within the tick.)"""
    poppy = robot("poppy_humanoid.yaml")
    motion = Motion(poppy, load_choreography(DATA / "poppy_punch_50hz.yaml", poppy),
                    SolverParams.from_robot(poppy))
    knee = poppy.joint("l_knee_y")
    q0 = motion.q.copy()
    with caplog.at_level("WARNING", logger="robotd.motion"):
        motion.v[knee.idx_v] = -200.0
        first = motion.step()
        motion.v[knee.idx_v] = -200.0
        second = motion.step()
    for tick in (first, second):
        sol = tick.solution
        assert sol.held and not sol.valid, sol.hold_reason
        assert "l_knee_y" in sol.hold_reason, sol.hold_reason
        assert np.all(sol.a == 0.0)
    assert np.array_equal(motion.q, q0) and not motion.v.any()
    said = [r for r in caplog.records if "holds its pose" in r.getMessage()]
    assert len(said) == 1, [r.getMessage() for r in caplog.records]
    assert np.all(np.isfinite(second.goal))
    after = motion.step()  # from rest the motion goes on
    assert not after.solution.held
