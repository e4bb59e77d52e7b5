"""The consistency solver, measured: strict rows exact, bounded near singularities, ZMP
recomputed independently, feet drift, hand errors, ranges, the value of the correction."""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robotd.apps.plot import failed_counts
from robotd.choreography import Choreography, load_choreography
from robotd.core.checks import CHECKS, VALIDITY, Check
from robotd.core.geometry import convex_hull
from robotd.model import load_robot
from robotd.model.robot import sole_corners
from robotd.motion.motion import Motion
from robotd.recording.generate import generate
from robotd.recording.npz import Recorder
from robotd.solver import SolverParams, State, Trajectory, Workspace, integrate, solve
from robotd.solver.active_set import ActiveSet
from robotd.solver.consistency import signed_margin
from robotd.solver.levels import levels_one_by_one, stacked_levels
from robotd.solver.limits import JointBox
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
        for row in strict:  # the contacts' rows as the solve stacks them for this step
            jac, rhs, _ = (row.row(kin, t, motion.params.dt) if row in motion.contacts.values()
                           else row.row(kin, t))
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


@pytest.mark.slow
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


@pytest.mark.parametrize("solver", ["python", "native"])
def test_a_crouch_into_the_ankles_bounds_brakes_with_both_feet_down(tmp_path, solver):
    """The Poppy's legs have five joints (no ankle roll): with both soles down its contact rows
    are nearly singular (their least singular value about 5e-4), and the strict level damps
    them. A CoM pulled 10 cm down and 3 cm forward drives both ankles into their bound; the
    ankles' range rows must then be kept with the contacts as the contacts alone are met, not to
    1e-6 of their right-hand side, which the damped contacts never are. Every tick is valid (no
    pose held), no ankle passes its range, the soles stay where they stood."""
    robot = load_robot(CONFIGS / "poppy_humanoid.yaml")
    path = tmp_path / "crouch.yaml"
    path.write_text("name: crouch\nhold: 0.5\ntracks:\n  com:\n    kind: com\n"
                    "    values: relative\n    keyframes:\n      - [0.0, [0.0, 0.0, 0.0]]\n"
                    "      - [1.0, [0.03, 0.0, -0.1]]\n      - [2.0, [0.0, 0.0, 0.0]]\n")
    choreo = load_choreography(path, robot)
    params = dataclasses.replace(SolverParams.from_robot(robot, None), solver=solver)
    rec = generate(robot, choreo, params)
    assert rec["valid"].all()
    names = list(rec["joint_names"])
    for side in ("l", "r"):
        j = names.index(f"{side}_ankle_y")
        joint = robot.joints[j]
        assert joint.name == f"{side}_ankle_y"
        ankle = rec["q"][:, 7 + j]
        assert joint.lower - 1e-9 <= ankle.min() and ankle.max() <= joint.upper + 1e-9
        assert min(ankle.min() - joint.lower, joint.upper - ankle.max()) < 0.01  # (at its bound)
    model, data = robot.model, robot.model.createData()
    start = {}
    for q in rec["q"]:
        pin.framesForwardKinematics(model, data, q)
        for c in robot.contacts:
            start.setdefault(c.name, data.oMf[c.frame_id].copy())
            assert np.linalg.norm(pin.log6(start[c.name].actInv(data.oMf[c.frame_id]))) < 1e-4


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


_tick_mod = importlib.import_module("robotd.solver.tick")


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
        stack = ws.stack(contacts, motion.tracks)
        jac, rhs, _ = stack.assemble(kin, t, v)
        rows = stack.split(jac.copy(), rhs.copy())
        scale = ws.joint_range.box(q, v, params).scale
        start = -params.nullspace_damping * scale * scale * v
        elbows = [j for j, n in enumerate(ws.names) if n.endswith(("_el", "_elbow"))]
        limits = {j: 0.5 for j in elbows} if i % 2 else {}
        strict = [rows.strict] + ([ws.joint_range.rows(limits)] if limits else [])
        eps = [1e-2] * len(strict)
        ref = levels_one_by_one(strict, eps, rows.low, rows.post, start, scale, params.sr_k0,
                                params.sr_w0)
        jac = np.concatenate([r.jac for r in strict] + [rows.low.jac, rows.post.jac])
        rhs = np.concatenate([r.rhs for r in strict] + [rows.low.rhs, rows.post.rhs])
        got = stacked_levels(start, jac, rhs, scale, [(len(r.rhs), 1e-2) for r in strict],
                             len(rows.low.rhs), len(rows.post.rhs), params.sr_k0, params.sr_w0)
        if got is not None:
            fast += 1
            with_limits += bool(limits)
            assert np.abs(got.a - ref.a).max() < 1e-7 * max(1.0, np.abs(ref.a).max())
            assert got.damping == pytest.approx(ref.damping, rel=1e-6, abs=1e-15)
            assert got.manipulability == pytest.approx(ref.manipulability, rel=1e-6)
        motion.step()
    assert fast > 150 and with_limits > 40, (fast, with_limits)  # the rest fell back


@pytest.mark.slow
def test_warm_start_plans_as_a_cold_start_with_one_solve_a_tick(robots, monkeypatch):
    """The human34 reach rests its waist roll on its bound for two thirds of the motion. Carried
    from tick to tick (as `Motion.step` does), its range row joins the first solve: the plan is
    the cold start's bit for bit, and the levels are solved once a tick instead of twice (the
    Python solver: the compiled core has its own passes)."""
    r = robots["human34"]
    passes = {"n": 0}
    stacked = _tick_mod.stacked_levels

    def counted(*args):
        passes["n"] += 1
        return stacked(*args)

    monkeypatch.setattr(_tick_mod, "stacked_levels", counted)
    runs = {}
    for warm in (False, True):
        motion = Motion(r, load_choreography(CHOREO / "human34_reach.yaml", r),
                        SolverParams.from_robot(r, solver="python"))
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
                                              motion.params.dt, contacts)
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
    ws = Workspace(r)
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


@pytest.mark.slow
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


def test_the_checks_are_one_enum_from_the_solve_to_the_recording_and_the_plot(robots):
    """A correcting motion (the OP3's fast rock, Python solver): every name in
    `Solution.failed` is a `Check`, in `Check` order; the recording's `check_names` are the
    enum's values (the strings of the NPZ format) and its `failed_checks` columns are the ticks'
    `failed`; the plot counts them per check, skipping names it does not know."""
    r = robots["op3"]
    params = SolverParams.from_robot(r, solver="python")
    motion = Motion(r, load_choreography(CHOREO / "op3_fast_rock.yaml", r), params)
    recorder = Recorder(motion)
    failed = []
    for _ in range(240):
        t, q, v = motion.t, motion.q, motion.v
        tick = motion.step()
        recorder.add(t, q, v, tick)
        failed.append(tick.solution.failed)
    assert any(failed), "the fast rock fails checks before its correction"
    order = list(Check)
    for names in failed:
        assert all(type(n) is Check for n in names)
        assert [order.index(n) for n in names] == sorted(order.index(n) for n in names)
    rec = recorder.recording()
    assert rec["check_names"].tolist() == ["pull", "friction", "zmp", "yaw", "margin", "capture"]
    assert rec["check_names"].tolist() == [c.value for c in CHECKS]
    for row, names in zip(rec["failed_checks"], failed, strict=True):
        assert [c for c, hit in zip(CHECKS, row, strict=True) if hit] == names
    counts = failed_counts(rec.arrays)
    assert counts and all(counts[c] == sum(c in n for n in failed) for c in counts)
    assert set(counts) == {c for n in failed for c in n}
    renamed = dict(rec.arrays, check_names=np.array(["pull", "friction", "zmp", "yaw",
                                                     "margin", "wobble"]))
    assert Check.CAPTURE not in failed_counts(renamed)
    assert {c: n for c, n in counts.items() if c != Check.CAPTURE} == failed_counts(renamed)
    assert {c for c in Check if c.validity} == VALIDITY == {Check.PULL, Check.FRICTION,
                                                            Check.ZMP, Check.YAW}


def _box(lo, hi):
    n = len(lo)
    return JointBox(np.asarray(lo, float), np.asarray(hi, float), np.ones(n))


@settings(max_examples=60, deadline=None)
@given(a=st.lists(st.floats(-50, 50), min_size=6, max_size=6),
       warm=st.lists(st.tuples(st.integers(0, 5), st.sampled_from([1, -1])), max_size=4,
                     unique_by=lambda x: x[0]))
def test_the_active_set_adds_the_worst_violators_and_saves_and_restores(a, warm):
    """The active set over a joint box: a warm start joins at its side's bound, on probation;
    `add_violators` takes at most three joints a pass not held yet, the furthest outside first,
    each at the bound it left; a saved set is a copy that later changes do not touch, and a set
    restored from it holds exactly its rows (none on probation)."""
    box = _box([-1.0] * 6, [2.0] * 6)
    active = ActiveSet.warm(tuple(warm), box)
    assert active.hinted == {j for j, _ in warm}
    assert all(active.joints[j] == (2.0 if s > 0 else -1.0) for j, s in warm)
    before = active.save()
    aj = np.array(a)
    excess = np.maximum(aj - box.hi, box.lo - aj)
    outside = [int(i) for i in np.argsort(-excess) if excess[i] > 1e-9]
    added = active.add_violators(aj, box)
    fresh = [i for i in outside if i not in before.joints][:3]
    assert added == bool(fresh)
    assert list(active.joints) == list(before.joints) + fresh
    for i in fresh:
        side = 1 if aj[i] > box.hi[i] else -1
        assert active.sides[i] == side
        assert active.joints[i] == (box.hi[i] if side > 0 else box.lo[i])
    assert dict(before.joints) == {j: (2.0 if s > 0 else -1.0) for j, s in warm}
    saved = active.save()
    active.drop(list(active.joints))
    assert not active.joints and not active.hinted
    back = ActiveSet.restored(saved)
    assert back.joints == saved.joints and back.sides == saved.sides and not back.hinted
    assert saved.warm_start() == tuple(sorted(saved.sides.items()))


def test_a_warm_start_row_is_unneeded_where_its_dual_pulls_inward():
    """A row θ̈ ≤ b (upper side) is needed where its dual y ≤ 0, a row θ̈ ≥ b where y ≥ 0;
    the others on probation are unneeded. Rows that joined after the warm start (not on
    probation) are never dropped this way; without duals every row on probation goes."""
    box = _box([-1.0] * 4, [1.0] * 4)
    active = ActiveSet.warm(((0, 1), (1, 1), (2, -1), (3, -1)), box)
    assert active.unneeded(np.array([0.5, -0.5, 0.5, -0.5])) == {0, 3}
    assert active.unneeded(None) == {0, 1, 2, 3}
    active.hinted = {1, 2}
    assert active.unneeded(np.array([0.5, -0.5, -0.5, -0.5])) == {2}
    assert active.drop({2}) and list(active.joints) == [0, 1, 3] and active.hinted == {1}


def test_the_limits_give_rows_that_hold_them_at_their_bounds(robots):
    """Joint range: the box keeps a joint from passing its bound when it takes the box's θ̈ for
    a tick and then brakes at `brake_acceleration`, and its rows pick out the joints held.
    Tilt: no row while the base is upright or without a limit; leaning past half the limit a
    row whose `rows` hold φ̈ at its bound, and which binds for a θ̈ leaning faster."""
    r = robots["op3"]
    ws = Workspace(r)
    params = SolverParams.from_robot(r, solver="python")
    jr = ws.joint_range
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = pin.integrate(r.model, r.q0, rng.normal(0, 0.05, r.model.nv))
        q[ws.idx_q] = rng.uniform(ws.lower, ws.upper)
        v = rng.normal(0, 1.0, r.model.nv)
        box = jr.box(q, v, params)
        assert (box.lo <= box.hi).all()
        vj = v[ws.idx_v] + box.hi * params.dt
        qj = q[ws.idx_q] + vj * params.dt
        feasible = np.abs(box.hi) < params.max_acceleration  # the acceleration limit did not win
        stop = qj + np.maximum(vj, 0.0) ** 2 / (2 * params.brake_acceleration)
        assert (stop[feasible] <= ws.upper[feasible] + 1e-9).all()
        assert ((box.scale > 0) & (box.scale <= 1)).all()
    held = {3: 0.5, 1: -2.0}
    rows = jr.rows(held)
    a = rng.normal(size=r.model.nv)
    assert np.array_equal(rows.jac @ a, a[ws.idx_v[[3, 1]]])
    assert rows.rhs.tolist() == [0.5, -2.0]
    kin = ws.kin.update(r.q0, np.zeros(r.model.nv))
    assert ws.tilt.row(kin, kin.v, params) is None
    lean = r.q0.copy()
    lean[3:7] = pin.Quaternion(pin.exp3(np.array([0.0, 0.8 * params.max_tilt, 0.0]))).coeffs()
    kin = ws.kin.update(lean, np.zeros(r.model.nv))
    assert ws.tilt.row(kin, kin.v, dataclasses.replace(params, max_tilt=None)) is None
    tilt = ws.tilt.row(kin, kin.v, params)
    assert tilt is not None and abs(tilt.row[4]) == pytest.approx(1.0)
    jac, rhs = tilt.rows()
    assert jac.shape == (1, r.model.nv) and rhs.tolist() == [tilt.hi]
    faster = tilt.row * (tilt.hi + 1.0)
    assert tilt.binds(faster) and not tilt.binds(tilt.row * (tilt.hi - 1.0))
