"""`robotd retarget` measured where the robot falls or stands: the swings it plans (at rest at
lift-off and landing, the foot down before its contact is made, within the robot's reach), the
solver's sole on the floor when each contact is made, and the CMU walk on the OP3 in MuJoCo
(upright, stance feet still) against the kinematic baseline."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robotd.apps.simulate import simulate, summary
from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.recording.generate import generate
from robotd.retarget.bvh import read_bvh
from robotd.retarget.feet import SIDES
from robotd.retarget.plan import Options, make_plan
from robotd.retarget.report import steps, touchdowns
from robotd.retarget.robot_parts import find_parts
from robotd.retarget.skeleton_map import resolve
from robotd.retarget.write import choreography_text
from robotd.solver import SolverParams
from tests.conftest import CONFIGS, MOCAP

OP3 = CONFIGS / "op3.yaml"
POPPY = CONFIGS / "poppy_humanoid.yaml"
WALK = MOCAP / "cmu_131_01.bvh"
HOP = MOCAP / "cmu_131_03.bvh"


def _plan(config, clip_path, **options):
    robot = load_robot(config)
    clip = read_bvh(clip_path)
    parts = find_parts(robot, {})
    opts = Options(**options)
    return robot, parts, opts, make_plan(clip, resolve(clip.names, None, clip_path), parts, opts)


def _written(tmp_path, robot, parts, opts, plan, name: str, clip_path):
    """The plan written as a choreography file (`robotd retarget`'s output) and loaded back."""
    out = tmp_path / f"{name}.yaml"
    out.write_text(choreography_text(plan, parts, name, clip_path.name, opts.key_rate,
                                     opts.kinematic))
    return load_choreography(out, robot)


def _swings(down: np.ndarray) -> list[tuple[int, int]]:
    """(lift-off, landing) sample indices of one foot's swings in the plan's schedule."""
    edges = np.flatnonzero(down[1:] != down[:-1]) + 1
    lifts = [int(k) for k in edges if not down[k]]
    lands = [int(k) for k in edges if down[k]]
    return [(a, min(b for b in lands if b > a)) for a in lifts if any(b > a for b in lands)]


@pytest.mark.parametrize(("config", "clip"), [(OP3, WALK), (OP3, HOP)])
def test_swings_start_and_land_at_rest_within_reach(config, clip):
    """Every planned swing: the sole at rest (below 5 mm/s and 0.05 rad/s; a swing peaks at
    0.2–0.5 m/s) at lift-off and when it is back on the floor; flat on the floor (z = 0) for
    at least the landing delay before its contact is made; at least the shortest swing long;
    and landing within the robot's reach of its place beside the standing foot."""
    robot, parts, opts, plan = _plan(config, clip)
    dt = 1.0 / opts.rate
    leg = parts.leg
    min_swing = opts.min_swing * np.sqrt(leg / 9.81)
    start = {s: parts.sole(s).translation[:2] for s in SIDES}
    start_yaw = {s: float(pin.rpy.matrixToRpy(parts.sole(s).rotation)[2]) for s in SIDES}
    n_swings = 0
    for side in SIDES:
        foot = plan.feet[side]
        v = np.gradient(foot.xyz, dt, axis=0)
        w = np.gradient(foot.yaw, dt)
        other = "right" if side == "left" else "left"
        for a, b in _swings(plan.down[side]):
            n_swings += 1
            floor = np.flatnonzero(foot.xyz[a:b, 2] <= 1e-9)
            on_floor = a + floor[floor > (b - a) // 2][0]  # where the path is back down
            for k in (a - 1, a, on_floor, b):
                assert np.linalg.norm(v[k]) < 5e-3 and abs(w[k]) < 0.05, (side, plan.t[k])
            assert (b - on_floor) * dt >= opts.land_delay - 1.5 * dt, (side, plan.t[b])
            assert np.all(foot.xyz[on_floor:b + 1, 2] == 0.0)
            assert (on_floor - a) * dt >= min_swing - 2 * dt, (side, plan.t[a])
            # where it lands, against its place beside the standing foot
            turn = plan.feet[other].yaw[b] - start_yaw[other]
            rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
            d = foot.xyz[b, :2] - plan.feet[other].xyz[b, :2] - rot @ (start[side] - start[other])
            h = plan.feet[other].yaw[b]
            along = np.cos(h) * d[0] + np.sin(h) * d[1]
            across = -np.sin(h) * d[0] + np.cos(h) * d[1]
            assert np.hypot(along / (opts.reach * leg), across / (opts.reach_side * leg)) \
                <= 1.0 + 1e-6, (side, plan.t[b])
    assert n_swings >= 6


@pytest.mark.parametrize("clip", [WALK, HOP])
def test_the_op3_lands_where_the_scaled_person_did(clip):
    """Every planned landing of the whole clip within 2 cm of where the scaled person's foot
    landed (the clips' stance feet slide under the person and their steps reach further than
    the OP3's legs: the horizontal scale is lowered until they fit, reported), and the steps
    kept: every lift-off of the person's is one of the robot's but for the hop's flight."""
    _, _, opts, plan = _plan(OP3, clip)
    st = steps(plan)
    assert len(st) >= 8
    assert max(s.error for s in st) <= opts.land_error + 5e-3
    shortened = [c for c in plan.changes if c.what == "steps shortened"]
    assert len(shortened) == 1 and f"scaled by {plan.travel:.2f}" in shortened[0].detail
    _, _, _, wide = _plan(OP3, clip, min_travel=1.0)  # the spread's scale alone: too far
    assert wide.travel > plan.travel
    assert max(s.error for s in steps(wide)) > 0.04


def test_a_robot_whose_soles_leave_no_room_for_the_capture_margin_keeps_both_feet_down():
    """The Poppy's soles are narrower than twice the solver's capture margin (zmp_margin +
    capture_margin from its config): its plan makes every step of the walk a weight shift, both
    feet down throughout, reported; the OP3's soles leave room, and it keeps the steps. The
    kinematic baseline keeps the person's steps on either."""
    for config, can in ((POPPY, False), (OP3, True)):
        robot, parts, _, plan = _plan(config, WALK)
        b = robot.config.control.balance
        widths = []
        for side in SIDES:
            poly = parts.feet[side].polygon
            widths.append(0.5 * float(np.ptp(poly[:, 1])))  # (the shipped soles: rectangles)
        assert parts.one_foot_room == pytest.approx(min(widths) - b.zmp_margin
                                                    - b.capture_margin, abs=2e-3)
        assert (parts.one_foot_room > 0) == can
        down = all(bool(plan.down[s].all()) for s in SIDES)
        assert down != can
        assert any(c.what == "no single support" for c in plan.changes) != can
        _, _, _, kin = _plan(config, WALK, kinematic=True)
        assert not all(bool(kin.down[s].all()) for s in SIDES)


def test_a_robot_whose_servos_are_too_soft_for_one_foot_keeps_both_feet_down(tmp_path):
    """The OP3's soles leave room for one foot, but with its servos as soft as 2 N·m/rad
    (`sim.actuator.kp`, the springs robotd models them as) its stance ankle and knee give way
    under gravity on either foot (`robotd.model.one_foot`): the walk's steps become weight
    shifts, reported with the joints that give way, and not as soles too narrow."""
    soft = tmp_path / "op3_soft.yaml"
    soft.write_text(OP3.read_text() + "\nsim: {actuator: {kp: 2.0}}\n")
    robot, parts, _, plan = _plan(soft, WALK)
    assert parts.one_foot_room > 0 and parts.too_soft is not None
    assert parts.too_soft.margin < 0 and "ank_pitch" in parts.too_soft.mode[0]
    assert all(bool(plan.down[s].all()) for s in SIDES)
    (change,) = [c for c in plan.changes if c.what == "no single support"]
    assert "too soft" in change.detail and parts.too_soft.mode[0] in change.detail
    assert "too narrow" not in change.detail
    _, shipped, _, _ = _plan(OP3, WALK)
    assert shipped.too_soft is None


def test_the_pelvis_never_rises_above_the_standing_pose():
    """A segment that starts where the person stands low (2 s into the walk, mid-step) has the
    person's pelvis rise above its first frame later on: the robot's CoM stays at or below its
    standing height (the config's pose, knees bent), reported as "pelvis height"."""
    _, parts, _, plan = _plan(OP3, WALK, start=2.0, end=8.0)
    assert float(plan.com[:, 2].max()) <= float(parts.com[2]) + 1e-12
    assert float(plan.com[:, 2].min()) < float(parts.com[2]) - 0.01  # (it does drop)
    assert any(c.what == "pelvis height" and "+0 mm" in c.detail for c in plan.changes)


def _stance_slip(robot, rec, events) -> float:
    """The largest horizontal drift of a simulated sole while its contact is active, from where
    it was 0.1 s after the contact was made (m)."""
    model, data = robot.model, robot.model.createData()
    t, q = np.asarray(rec["t"]), np.asarray(rec["sim_q"])
    worst = 0.0
    for c in robot.contacts:
        on = [(0.0, True)] + [(e.t, e.active) for e in events if e.contact == c.name]
        for j, (t0, active) in enumerate(on):
            t1 = on[j + 1][0] if j + 1 < len(on) else t[-1] + 1.0
            sel = np.flatnonzero((t >= t0 + 0.1) & (t < t1))
            if not active or len(sel) < 2:
                continue
            soles = []
            for k in sel:
                pin.framesForwardKinematics(model, data, q[k])
                soles.append(data.oMf[c.frame_id].translation[:2].copy())
            soles = np.array(soles)
            worst = max(worst, float(np.max(np.linalg.norm(soles - soles[0], axis=1))))
    return worst


@pytest.mark.slow
def test_walk_stands_in_physics_where_the_kinematic_baseline_falls(tmp_path):
    """The whole CMU walk (131_01) on the OP3: every tick of the solver's run valid, each
    contact made with the solver's sole within 1 mm of the floor and 2 mm of its planned place;
    in MuJoCo (the daemon loop, the choreography's 2 s hold after it) upright ≥ 0.95 throughout,
    the stance soles still within 5 mm. The kinematic baseline of the same clip falls or slips
    more."""
    robot, parts, opts, plan = _plan(OP3, WALK)
    choreo = _written(tmp_path, robot, parts, opts, plan, "walk", WALK)
    rec = generate(robot, choreo, SolverParams.from_robot(robot, None))
    assert np.asarray(rec["valid"]).all()
    td = touchdowns(plan, rec)
    assert len(td) >= 6
    for d in td:
        assert abs(d.height) <= 1e-3 and d.miss <= 2e-3, d
    sim = simulate(robot, choreo)
    s = summary(sim)
    assert not s["fell"] and s["upright_min"] >= 0.95, s
    slip = _stance_slip(robot, sim, choreo.events)
    assert slip <= 5e-3, slip

    _, _, kopts, kplan = _plan(OP3, WALK, kinematic=True)
    kchoreo = _written(tmp_path, robot, parts, kopts, kplan, "walk_kinematic", WALK)
    ksim = simulate(robot, kchoreo, consistency=False)
    ks = summary(ksim)
    assert ks["fell"] or _stance_slip(robot, ksim, kchoreo.events) > slip, ks


@pytest.mark.slow
@pytest.mark.parametrize("clip", [WALK, HOP])
def test_the_poppy_keeps_every_tick_valid_and_stands(tmp_path, clip):
    """The Poppy (five-joint legs, no ankle roll) on both CMU clips, both feet down throughout:
    its pelvis turns no further than its legs let it with both soles down (the plan's twist
    within `LegReach.yaw`, reported), every tick of the solver's run is valid (no pose held where
    an ankle meets its bound), and in MuJoCo it stays upright ≥ 0.95, the soles still within
    5 mm."""
    robot, parts, opts, plan = _plan(POPPY, clip)
    less, more = parts.reach.yaw
    feet_yaw = 0.5 * sum(plan.feet[s].yaw - plan.feet[s].yaw[0] for s in SIDES)
    twist = plan.pelvis_rpy[:, 2] - feet_yaw
    assert less - 1e-9 <= twist.min() and twist.max() <= more + 1e-9
    assert any("legs' reach" in c.detail for c in plan.changes if c.what == "pelvis turn")
    choreo = _written(tmp_path, robot, parts, opts, plan, "poppy", clip)
    rec = generate(robot, choreo, SolverParams.from_robot(robot, None))
    assert np.asarray(rec["valid"]).all()
    sim = simulate(robot, choreo)
    s = summary(sim)
    assert not s["fell"] and s["upright_min"] >= 0.95, s
    assert _stance_slip(robot, sim, choreo.events) <= 5e-3
