"""The contact projection after the integrator's step (robotd/solver/projection.py): measured
against the contact frames' placements computed again with Pinocchio."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.motion.motion import base_frame
from robotd.solver import SolverParams, Workspace
from robotd.solver.kinematics import Kinematics
from robotd.solver.projection import ROTATION_TOLERANCE, TOLERANCE, WEAK, ContactProjection
from robotd.solver.tracks.base import Gains
from robotd.solver.tracks.contact import ContactTrack
from tests.conftest import CONFIGS
from tests.support.strict import run, write_choreography

STANDING = ("human34.yaml", "op3.yaml", "poppy_humanoid.yaml")


@functools.cache
def setup(name: str):
    """The robot, its workspace and its active contacts anchored at the start pose."""
    r = load_robot(CONFIGS / name)
    kin = Kinematics(r.model).update(r.q0, np.zeros(r.model.nv))
    contacts = [ContactTrack.at_current_pose(c, kin, Gains(0.0, 0.0))
                for c in r.contacts if c.active]
    return r, Workspace(r), contacts


def offsets(r, q: np.ndarray, contacts) -> tuple[float, float]:
    """(largest position error [m], largest rotation error [rad]) of the contacts at q."""
    data = r.model.createData()
    pin.framesForwardKinematics(r.model, data, q)
    pos = [np.linalg.norm(data.oMf[c.frame_id].translation - c.reference.translation)
           for c in contacts]
    rot = [np.linalg.norm(pin.log3(c.reference.rotation.T @ data.oMf[c.frame_id].rotation))
           for c in contacts]
    return max(pos), max(rot)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(STANDING), seed=st.integers(0, 2**31 - 1),
       size=st.floats(2e-4, 2e-3))
def test_one_step_puts_the_contacts_back_on_their_anchors(name, seed, size):
    """A configuration moved off its two contacts by up to 2 mm and 2 mrad (the joints and the
    base alike): one step brings both back within 5 µm (a bent standing leg is well posed), by a
    motion of at most |e| / WEAK."""
    r, ws, contacts = setup(name)
    rng = np.random.default_rng(seed)
    q = pin.integrate(r.model, r.q0, rng.normal(0.0, size, r.model.nv))
    before = ws.projection.errors(q, contacts)
    out = ws.projection(q, contacts)
    pos, rot = offsets(r, out, contacts)
    assert pos <= max(5e-6, 0.01 * np.abs(before).max()), (pos, np.abs(before).max())
    assert rot <= max(5e-5, 0.01 * np.abs(before).max())
    delta = pin.difference(r.model, q, out)
    assert np.linalg.norm(delta) <= np.linalg.norm(before) / WEAK + 1e-12
    assert np.all(np.isfinite(out))


def test_within_the_tolerances_the_configuration_is_left_as_it_is():
    r, ws, contacts = setup("op3.yaml")
    q = pin.integrate(r.model, r.q0, np.r_[0.5 * TOLERANCE, np.zeros(r.model.nv - 1)])
    assert ws.projection(q, contacts) is q
    assert ws.projection(r.q0, []) is r.q0
    # a rotation past its tolerance is corrected though the positions are within theirs
    twist = np.zeros(r.model.nv)
    twist[5] = 3 * ROTATION_TOLERANCE  # the base's yaw: both soles turn about the pelvis
    q = pin.integrate(r.model, r.q0, twist)
    out = ws.projection(q, contacts)
    assert out is not q
    assert offsets(r, out, contacts)[1] < 1e-6


def test_a_direction_the_legs_can_hardly_move_the_soles_is_not_forced():
    """A Poppy with straight legs, its soles' error 1 mm along the contacts' weakest direction
    (their Jacobian's smallest singular value, far below WEAK): the undamped step would be
    |e|/σ; the damped one is σ |e| / WEAK², finite, and leaves most of that error for the rows."""
    r, ws, _ = setup("poppy_humanoid.yaml")
    q = r.q0.copy()
    names = {j.name: j for j in r.joints}
    for name in ("l_hip_y", "l_knee_y", "l_ankle_y", "r_hip_y", "r_knee_y", "r_ankle_y"):
        q[names[name].idx_q] = 0.0
    data = r.model.createData()
    pin.computeJointJacobians(r.model, data, q)
    pin.updateFramePlacements(r.model, data)
    active = [c for c in r.contacts if c.active]
    jac = np.vstack([pin.getFrameJacobian(r.model, data, c.frame_id,
                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
                     for c in active])
    u, sigma, _ = np.linalg.svd(jac)
    assert sigma[-1] < 0.1 * WEAK, sigma
    e = 1e-3 * u[:, -1]
    contacts = []
    for k, c in enumerate(active):
        m = data.oMf[c.frame_id]
        anchor = pin.SE3(pin.exp3(e[6 * k + 3:6 * k + 6]) @ m.rotation,
                         m.translation + e[6 * k:6 * k + 3])
        contacts.append(ContactTrack(c, anchor, Gains(0.0, 0.0)))
    out = ws.projection(q, contacts)
    step = np.linalg.norm(pin.difference(r.model, q, out))
    assert np.all(np.isfinite(out))
    assert step <= 1e-3 / WEAK
    assert step <= 2 * sigma[-1] * 1e-3 / WEAK**2 + 1e-9
    after = np.linalg.norm(ws.projection.errors(out, contacts))
    assert 0.5e-3 < after < 1e-3


def test_a_fast_target_at_a_low_rate_keeps_the_soles_within_micrometres(tmp_path):
    """A human34's pelvis sent 30 cm sideways-back in 0.2 s at 50 Hz: without the projection a
    sole ended a step 0.58 mm off its anchor (the contact rows' O(dt³) remainder)."""
    r, _, _ = setup("human34.yaml")
    frame = r.model.frames[base_frame(r)].name
    offset = [0.3 * float(np.cos(5.5)), 0.3 * float(np.sin(5.5)), 0.0]
    spec = {"kind": "position", "target": frame, "values": "relative",
            "keyframes": [[0.0, [0.0, 0.0, 0.0]], [0.2, offset], [0.4, [0.0, 0.0, 0.0]]]}
    path = write_choreography(tmp_path / "fast.yaml", {"pelvis": spec}, hold=0.15)
    choreo = load_choreography(path, r)
    audit = run(r, choreo, SolverParams.from_robot(r, 50), duration=0.55)
    assert audit.invalid_integrated == 0 and audit.chain_clamps == 0
    assert audit.max_drift <= 2 * TOLERANCE, audit.lines()


def test_a_joint_at_its_bound_is_held_there_and_the_others_correct():
    """An OP3 knee moved 1 mm-worth off its contact and held at a bound in the direction the
    correction would take it (as a knee at the end of its range is): the step keeps it within
    the range exactly and puts the sole back with the other joints (the free base and the rest
    of the leg: most of the error, the rest in directions they move the sole only weakly)."""
    r, ws, contacts = setup("op3.yaml")
    k = next(i for i, j in enumerate(r.joints) if "knee" in j.name)
    q = r.q0.copy()
    q[r.joints[k].idx_q] -= 0.01
    free = ContactProjection(r.model, ws.idx_q, ws.idx_v, ws.lower, ws.upper)(q, contacts)
    assert free[r.joints[k].idx_q] > q[r.joints[k].idx_q] + 1e-3  # unbounded, it goes back up
    upper = ws.upper.copy()
    upper[k] = q[r.joints[k].idx_q]
    held = ContactProjection(r.model, ws.idx_q, ws.idx_v, ws.lower, upper)(q, contacts)
    qj = held[ws.idx_q]
    assert np.all(qj <= upper) and np.all(qj >= ws.lower)
    assert held[r.joints[k].idx_q] == q[r.joints[k].idx_q]
    before = offsets(r, q, contacts)[0]
    assert offsets(r, held, contacts)[0] < 0.1 * before, (before, offsets(r, held, contacts))


def test_a_new_anchor_is_seen_at_once():
    """The soles' anchors are compared from a cache: contacts made again elsewhere (a landing
    makes a new one every tick) are checked against their own anchors on the very next call."""
    r, _, contacts = setup("op3.yaml")
    ws = Workspace(r)
    assert ws.projection(r.q0, contacts) is r.q0
    moved = []
    for c in contacts:
        anchor = pin.SE3(c.reference)
        anchor.translation[2] -= 1e-4
        moved.append(ContactTrack(c.contact, anchor, Gains(0.0, 0.0)))
    out = ws.projection(r.q0, moved)
    assert out is not r.q0
    assert offsets(r, out, moved)[0] < 1e-6
