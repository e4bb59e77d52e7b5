"""The consistency solver, measured: strict rows exact, bounded near singularities, ZMP
recomputed independently, feet drift, hand errors, ranges, the value of the correction."""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robotd.choreography import Choreography, load_choreography
from robotd.generate import generate
from robotd.geometry import convex_hull
from robotd.model import load_robot
from robotd.model.robot import sole_corners
from robotd.motion import Motion
from robotd.solver import SolverParams, State, Trajectory, integrate, solve
from robotd.solver.consistency import signed_margin
from robotd.solver.tracks import ComTrack, FramePositionTrack, Gains
from tests.conftest import CONFIGS

CHOREO = CONFIGS / "choreography"


@pytest.fixture(scope="module")
def robots():
    return {"op3": load_robot(CONFIGS / "op3.yaml"),
            "human34": load_robot(CONFIGS / "human34.yaml")}


_RUNS: dict = {}


def run(robots, robot: str, choreo: str, consistency: bool = True):
    key = (robot, choreo, consistency)
    if key not in _RUNS:
        r = robots[robot]
        c = load_choreography(CHOREO / f"{choreo}.yaml", r)
        _RUNS[key] = (r, c, generate(r, c, SolverParams.from_robot(r, consistency=consistency)))
    return _RUNS[key]


def independent(robot, rec):
    """ZMP, support-polygon margin, sole positions and frame positions recomputed from
    (q, v, a) alone with a fresh Pinocchio data and pin.rnea — nothing from the solver."""
    model = robot.model
    data = model.createData()
    out = {"zmp": [], "margin": [], "soles": [], "frames": {}}
    for q, v, a in zip(rec["q"], rec["v"], rec["a"], strict=True):
        tau = pin.rnea(model, data, q, v, a)
        pin.framesForwardKinematics(model, data, q)
        w = data.oMi[1].act(pin.Force(tau[:6]))
        f, n = w.linear, w.angular
        zmp = np.array([-n[1] / f[2], n[0] / f[2]])
        corners = np.vstack([sole_corners(data, c) for c in robot.contacts if c.active])
        out["zmp"].append(zmp)
        out["margin"].append(signed_margin(convex_hull(corners[:, :2]), zmp))
        out["soles"].append(corners)
    out["zmp"], out["margin"], out["soles"] = map(np.array, (out["zmp"], out["margin"],
                                                             out["soles"]))
    return out


def frame_position(robot, q, name):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.frame_id(name)].translation.copy()


@pytest.mark.parametrize("robot,choreo", [("human34", "human34_reach"), ("op3", "op3_reach")])
def test_reach_is_balanced_and_ends_on_target(robots, robot, choreo):
    r, c, rec = run(robots, robot, choreo)
    ind = independent(r, rec)
    assert np.allclose(ind["zmp"], rec["zmp"], atol=1e-3)  # independent pin.rnea, within 1 mm
    drift = np.linalg.norm(ind["soles"] - ind["soles"][0], axis=2).max()
    assert drift < 1e-3, f"feet drifted {drift * 1e3:.3f} mm"
    assert ind["margin"].min() > 0, "ZMP left the support polygon"
    assert rec["valid"].all()
    hand = next(t for t in c.tracks if t.name == "right_hand")
    start = frame_position(r, rec["q"][0], "r_hand")
    target = start + hand.trajectory.values[-1]
    final = frame_position(r, rec["q"][-1], "r_hand")
    assert np.linalg.norm(final - target) < 5e-3
    goal = rec["goal"]
    assert (goal >= rec["joint_lower"] - 1e-12).all() and (goal <= rec["joint_upper"] + 1e-12).all()
    assert not rec["clamped"].any(), "the range rows should stop joints before the clamp acts"


def test_high_priority_rows_are_met_exactly(robots):
    """Contacts and a strict head orientation: J θ̈ + J̇v = r̈_ref to 1e-8."""
    r = robots["op3"]
    c = load_choreography(CHOREO / "op3_reach.yaml", r)
    next(t for t in c.tracks if t.name == "head_level").priority = "high"
    motion = Motion(r, c, SolverParams.from_robot(r))
    for _ in range(150):
        q, v, t = motion.q.copy(), motion.v.copy(), motion.t
        tick = motion.step()
        kin = motion.ws.kin.update(q, v)
        strict = list(motion.contacts.values()) + [x for x in motion.tracks
                                                   if x.priority == "high"]
        for row in strict:
            jac, rhs, _ = row.row(kin, t)
            assert np.abs(jac @ tick.solution.a - rhs).max() < 1e-8, row.name


@pytest.mark.parametrize("robot,choreo", [("human34", "human34_fast_reach"),
                                          ("op3", "op3_fast_sway")])
def test_fast_motion_needs_the_consistency_check(robots, robot, choreo):
    """Planned without the check the ZMP leaves the polygon; the consistent plan keeps it at
    least `balance.zmp_margin` inside (the correction's ZMP rows hold exactly) at every tick."""
    _, _, loose = run(robots, robot, choreo, consistency=False)
    r, _, tight = run(robots, robot, choreo, consistency=True)
    out = independent(r, loose)["margin"]
    ins = independent(r, tight)["margin"]
    assert out.min() < -0.01, "the kinematic-only baseline should put the ZMP outside"
    margin = r.config.control.balance.zmp_margin
    assert ins.min() > margin - 1e-4, f"consistent run came {ins.min() * 1e3:.1f} mm from the edge"
    assert tight["corrected"].any() and tight["valid"].all()
    assert not loose["valid"].all()


def _tilt(q: np.ndarray) -> float:
    """Angle of the base's z axis from world z (the free-flyer's quaternion in q[3:7])."""
    rot = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    return float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))


def test_base_never_leans_past_its_tilt_limit(robots):
    """The fast rock's correction steers the capture point back partly by pitching the trunk
    (the hip strategy): 12.7° (0.22 rad) without a limit since the correction starts from the
    rigid-body motion of its wrench (43° before). The base's tilt row holds it at the limit
    (here 0.15 rad, below what the rock needs, so that the row binds); the tilt is recomputed
    from q."""
    r, c, rec = run(robots, "op3", "op3_fast_rock")
    configured = r.config.control.balance.max_tilt
    assert max(_tilt(q) for q in rec["q"]) <= configured + 1e-3
    limit = 0.15
    held = generate(r, c, SolverParams.from_robot(r, max_tilt=limit))
    tilts = np.array([_tilt(q) for q in held["q"]])
    assert limit - 0.02 < tilts.max() <= limit + 1e-3
    assert held["valid"].all()
    loose = generate(r, c, SolverParams.from_robot(r, max_tilt=None))
    assert max(_tilt(q) for q in loose["q"]) > limit + 0.05


def test_unreachable_target_degrades_smoothly(robots):
    r, _, rec = run(robots, "op3", "op3_unreachable")
    assert np.isfinite(rec["a"]).all() and np.isfinite(rec["q"]).all()
    assert np.abs(rec["a"]).max() < 150, "accelerations must stay bounded"
    assert independent(r, rec)["margin"].min() > 0 and rec["valid"].all()
    assert rec["track_error"][-1, list(rec["track_names"]).index("right_hand")] > 0.05


@pytest.mark.parametrize("consistency", [True, False])
def test_stretched_knee_and_unreachable_targets_stay_bounded(robots, consistency):
    """human34 standing on straight knees (singular legs), the CoM pulled 20 cm up and the right
    hand 1 m forward (both unreachable): no NaN and bounded θ̈, tick after tick."""
    r = robots["human34"]
    q0 = r.q0.copy()
    for j in r.joints:
        if j.name.endswith(("knee", "hip_pitch", "ankle_pitch")):
            q0[j.idx_q] = 0.0
    up = ComTrack("up", Trajectory(np.array([0.0, 0.5]), np.array([[0, 0, 0], [0, 0, 0.2]])),
                  gains=Gains(100, 20))
    reach = FramePositionTrack("arm", r.frame_id("r_hand"),
                               Trajectory(np.array([0.0, 0.5]), np.array([[0, 0, 0], [1, 0, 0]])))
    params = SolverParams.from_robot(r, consistency=consistency)
    motion = Motion(r, Choreography("singular", 2.0, [up, reach]), params, q=_grounded(r, q0))
    joints = motion.ws.idx_v
    for _ in range(400):
        tick = motion.step()
        a = tick.solution.a
        assert np.isfinite(a).all() and np.isfinite(tick.q).all()
        assert np.abs(a[joints]).max() <= params.max_acceleration + 1e-9
        assert np.abs(a[:6]).max() < 1e3  # the base follows from bounded joints


def _grounded(robot, q):
    q = q.copy()
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    q[2] -= min(sole_corners(data, c)[:, 2].min() for c in robot.contacts)
    return q


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(offset=st.tuples(*[st.floats(-0.06, 0.06)] * 3),
       com=st.tuples(*[st.floats(-0.01, 0.01)] * 2), duration=st.floats(0.2, 1.0))
def test_random_feasible_targets_never_give_non_finite_output(robots, offset, com, duration):
    r = robots["op3"]
    hand = FramePositionTrack("hand", r.frame_id("l_hand"),
                              Trajectory(np.array([0.0, duration]), np.array([[0, 0, 0], offset])))
    body = ComTrack("com", Trajectory(np.array([0.0, duration]), np.array([[0, 0], com])),
                    horizontal=True, weight=3, gains=Gains(50, 14))
    motion = Motion(r, Choreography("random", 1.0, [hand, body]), SolverParams.from_robot(r))
    for _ in range(60):
        tick = motion.step()
        s = tick.solution
        assert np.isfinite(s.a).all() and np.isfinite(tick.q).all()
        assert np.isfinite(s.zmp).all() and np.isfinite(s.wrench).all()


def test_solve_is_a_pure_function(robots):
    """The same inputs give the same θ̈, whatever was solved in between."""
    r = robots["op3"]
    motion = Motion(r, load_choreography(CHOREO / "op3_reach.yaml", r), SolverParams.from_robot(r))
    for _ in range(40):
        motion.step()
    state = State(motion.t, motion.q.copy(), motion.v.copy())
    contacts = list(motion.contacts.values())
    first = solve(motion.ws, state, motion.tracks, contacts, motion.params).a
    solve(motion.ws, State(0.0, r.q0, np.ones(r.model.nv)), motion.tracks, contacts, motion.params)
    again = solve(motion.ws, state, motion.tracks, contacts, motion.params).a
    assert np.array_equal(first, again)


_solve_mod = importlib.import_module("robotd.solver.solve")


@pytest.mark.parametrize("robot,choreo", [("human34", "human34_reach"), ("op3", "op3_reach"),
                                          ("op3", "op3_unreachable")])
def test_stacked_levels_equal_the_levels_one_by_one(robots, robot, choreo):
    """The one-Cholesky solve of all levels is the prioritised solve, not an approximation:
    against strict → tracks → posture solved in turn, at every tick of whole motions (with the
    joint-range rows those motions activate)."""
    r = robots[robot]
    motion = Motion(r, load_choreography(CHOREO / f"{choreo}.yaml", r), SolverParams.from_robot(r))
    ws, params, contacts = motion.ws, motion.params, list(motion.contacts.values())
    fast = with_limits = 0
    for i in range(300):
        q, v, t = motion.q, motion.v, motion.t
        kin = ws.kin.update(q, v)
        rows = _solve_mod._rows(ws, kin, t, motion.tracks, contacts, {})
        _, _, scale = _solve_mod.joint_box(ws, q, v, params)
        start = -params.nullspace_damping * scale * scale * v
        elbows = [j for j, n in enumerate(ws.names) if n.endswith(("_el", "_elbow"))]
        limits = {j: 0.5 for j in elbows} if i % 2 else {}
        strict_jac = [rows.strict_jac] + ([ws.eye_rows[list(limits)]] if limits else [])
        strict_rhs = [rows.strict_rhs] + ([np.array(list(limits.values()))] if limits else [])
        eps = [1e-2] * len(strict_jac)
        ref = _solve_mod._levels_one_by_one(rows, strict_jac, strict_rhs, eps, start, scale,
                                            params)
        jac = np.concatenate(strict_jac + [rows.low_jac, rows.post_jac])
        rhs = np.concatenate(strict_rhs + [rows.low_rhs, rows.post_rhs])
        got = _solve_mod.stacked_levels(start, jac, rhs, scale,
                                        [(len(x), 1e-2) for x in strict_rhs],
                                        len(rows.low_rhs),
                                        len(rows.post_rhs), params.sr_k0, params.sr_w0)
        if got is not None:
            fast += 1
            with_limits += bool(limits)
            assert np.abs(got[0] - ref[0]).max() < 1e-7 * max(1.0, np.abs(ref[0]).max())
            assert got[1] == pytest.approx(ref[1], rel=1e-6, abs=1e-15)
            assert got[2] == pytest.approx(ref[2], rel=1e-6)
        motion.step()
    assert fast > 150 and with_limits > 40, (fast, with_limits)  # the rest fell back


def test_warm_start_plans_as_a_cold_start_with_one_solve_a_tick(robots, monkeypatch):
    """The human34 reach rests its waist roll on its bound for two thirds of the motion. Carried
    from tick to tick (as `Motion.step` does), its range row joins the first solve: the plan is
    the cold start's bit for bit, and the levels are solved once a tick instead of twice."""
    r = robots["human34"]
    passes = {"n": 0}
    stacked = _solve_mod.stacked_levels

    def counted(*args):
        passes["n"] += 1
        return stacked(*args)

    monkeypatch.setattr(_solve_mod, "stacked_levels", counted)
    runs = {}
    for warm in (False, True):
        motion = Motion(r, load_choreography(CHOREO / "human34_reach.yaml", r),
                        SolverParams.from_robot(r))
        contacts = list(motion.contacts.values())
        active, out, limited = (), [], 0
        passes["n"] = 0
        for _ in range(600):
            sol = solve(motion.ws, State(motion.t, motion.q, motion.v, active), motion.tracks,
                        contacts, motion.params)
            active = sol.active if warm else ()
            limited += bool(sol.limited)
            out.append(sol.a.copy())
            motion.q, motion.v, _ = integrate(motion.ws, motion.q, motion.v, sol.a,
                                              motion.params.dt)
            motion.t += motion.params.dt
        runs[warm] = (np.array(out), passes["n"], limited)
    (cold, cold_passes, cold_limited), (warm, warm_passes, warm_limited) = runs[False], runs[True]
    assert np.array_equal(cold, warm)
    assert cold_limited == warm_limited > 300
    # Cold: a second solve on every tick with the row; warm: only on the tick it first joins.
    assert cold_passes == 600 + cold_limited and warm_passes == 601


def test_a_warm_start_row_the_solve_does_not_need_is_dropped(robots):
    """A range row carried over for a joint far from its bound (held at its acceleration limit,
    which would fling it) has a dual pulling the joint back inward: it is dropped, and the solve
    is the cold one."""
    r = robots["op3"]
    motion = Motion(r, load_choreography(CHOREO / "op3_reach.yaml", r), SolverParams.from_robot(r))
    for _ in range(50):
        motion.step()
    contacts = list(motion.contacts.values())
    ws = motion.ws
    elbow = next(j for j, n in enumerate(ws.names) if n.endswith("_el"))
    state = State(motion.t, motion.q, motion.v)
    cold = solve(ws, state, motion.tracks, contacts, motion.params)
    assert not cold.active
    for side in (1, -1):
        warm = solve(ws, State(state.t, state.q, state.v, ((elbow, side),)), motion.tracks,
                     contacts, motion.params)
        assert warm.active == () and warm.limited == []
        assert np.allclose(warm.a, cold.a, rtol=0, atol=1e-12)


def test_support_polygon_is_the_hull_of_the_sole_corners_every_tick(robots):
    """The cached hull indices never give a polygon other than the hull itself, while the feet
    move (here: the base and legs at random poses) or contacts change."""
    r = robots["op3"]
    ws = _solve_mod.Workspace(r)
    data = r.model.createData()
    rng = np.random.default_rng(3)
    q = r.q0.copy()
    for i in range(200):
        if i % 20 == 0:
            q = pin.integrate(r.model, r.q0, rng.normal(0, 0.3, r.model.nv))
        q = pin.integrate(r.model, q, rng.normal(0, 0.002, r.model.nv))
        pin.framesForwardKinematics(r.model, data, q)
        contacts = r.contacts if i % 50 < 40 else r.contacts[:1]
        got = ws.hull.polygon(data, contacts)
        want = convex_hull(np.vstack([sole_corners(data, c) for c in contacts])[:, :2])
        assert got.shape == want.shape and np.allclose(np.roll(got, 0, 0), want, atol=1e-12) \
            or _same_cycle(got, want)


def _same_cycle(a, b):
    if a.shape != b.shape:
        return False
    return any(np.allclose(np.roll(a, k, axis=0), b, atol=1e-12) for k in range(len(a)))


def test_pause_brings_the_body_to_rest_and_resume_continues(robots):
    """A paused motion keeps solving with its clock stopped: the reach decelerates to rest at
    the targets of the paused instant (bounded accelerations, feet still, every tick valid),
    and after resuming it ends on target as an uninterrupted run does."""
    r = robots["op3"]
    motion = Motion(r, load_choreography(CHOREO / "op3_reach.yaml", r),
                    SolverParams.from_robot(r))
    for _ in range(60):
        motion.step()
    assert np.abs(motion.v).max() > 0.2
    motion.pause()
    t = motion.t
    for _ in range(300):
        tick = motion.step()
        assert tick.solution.valid and np.abs(tick.solution.a).max() < 100
    assert motion.t == t and np.abs(motion.v).max() < 1e-2
    assert max(tick.solution.track_errors[c.name] for c in r.contacts) < 1e-3
    motion.resume()
    while motion.t < motion.choreography.duration:
        tick = motion.step()
    assert tick.solution.track_errors["right_hand"] < 0.005


def test_contact_schedule_stands_on_one_foot(robots):
    """op3_stand_on_right: the weight moves over the right foot, the left contact is released
    (the support polygon becomes the right sole alone: the ZMP stays inside it), the foot goes
    3 cm up and comes back to the floor within a millimetre, and the contact is made again
    there; the right foot never moves."""
    r, c, rec = run(robots, "op3", "op3_stand_on_right")
    assert rec["valid"].all()
    out = independent(r, rec)
    lf, rf = (next(x for x in r.contacts if x.name == n) for n in ("l_foot", "r_foot"))
    data = r.model.createData()
    heights, right = [], []
    for q in rec["q"]:
        pin.framesForwardKinematics(r.model, data, q)
        heights.append(float(data.oMf[lf.frame_id].translation[2]))
        right.append(data.oMf[rf.frame_id].translation.copy())
    heights = np.array(heights)
    single = (rec["t"] > 2.1) & (rec["t"] < 4.7)
    sole_area = np.array([_area(p) for p in rec["polygon"]])
    assert sole_area[single].max() < 0.6 * sole_area[0], "one sole only while the foot is up"
    assert heights.max() == pytest.approx(0.03, abs=1e-3)
    assert abs(heights[-1]) < 1e-3 and heights.min() > -1e-3, "back on the floor, never below"
    assert np.abs(np.array(right) - right[0]).max() < 1e-3
    # The ZMP (recomputed with pin.rnea) inside the right sole alone while the left is up.
    for q, zmp in zip(rec["q"][single], out["zmp"][single], strict=True):
        pin.framesForwardKinematics(r.model, data, q)
        assert signed_margin(convex_hull(sole_corners(data, rf)[:, :2]), zmp) > 0.005


def _area(poly: np.ndarray) -> float:
    p = poly[np.isfinite(poly[:, 0])]
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
