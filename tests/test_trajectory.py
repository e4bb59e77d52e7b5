"""Keyframe interpolation: continuous acceleration, exact keyframes, hold after the last."""

import numpy as np
import pytest

from robotd.solver import Trajectory


@pytest.mark.parametrize("interpolation", ["quintic", "spline"])
def test_passes_through_keyframes_and_holds(interpolation):
    traj = Trajectory(np.array([0.0, 1.0, 2.5]), np.array([[0.0, 1.0], [0.3, -1.0], [0.1, 0.0]]),
                      interpolation)
    for t, x in zip(traj.times, traj.values, strict=True):
        assert np.allclose(traj.sample(t).value, x)
    late = traj.sample(10.0)
    assert np.allclose(late.value, [0.1, 0.0]) and not late.velocity.any()
    assert np.allclose(traj.sample(-1).value, [0.0, 1.0])


@pytest.mark.parametrize("interpolation", ["quintic", "spline"])
def test_velocity_and_acceleration_are_continuous_and_consistent(interpolation):
    traj = Trajectory(np.array([0.0, 0.7, 2.0]), np.array([[0.0], [0.2], [-0.1]]), interpolation)
    ts = np.linspace(-0.2, 2.3, 5001)
    x = np.array([traj.sample(t).value[0] for t in ts])
    xd = np.array([traj.sample(t).velocity[0] for t in ts])
    xdd = np.array([traj.sample(t).acceleration[0] for t in ts])
    dt = ts[1] - ts[0]
    assert np.allclose(np.gradient(x, dt)[2:-2], xd[2:-2], atol=2e-3)
    assert np.allclose(np.gradient(xd, dt)[2:-2], xdd[2:-2], atol=5e-2)
    assert np.max(np.abs(np.diff(xdd))) < 0.05  # no jump in acceleration, knots and ends included


def test_quintic_never_overshoots():
    traj = Trajectory(np.array([0.0, 1.0]), np.array([[0.0], [0.1]]))
    x = [traj.sample(t).value[0] for t in np.linspace(0, 1, 101)]
    assert min(x) >= 0 and max(x) <= 0.1 and np.all(np.diff(x) >= 0)


def test_times_must_increase():
    with pytest.raises(ValueError):
        Trajectory(np.array([0.0, 0.0]), np.array([[0.0], [1.0]]))


def test_spline_samples_equal_scipys_bspline_and_its_derivatives():
    """The per-interval Taylor form is the same quintic as scipy's B-spline (value, velocity,
    acceleration), knots included."""
    from scipy.interpolate import make_interp_spline

    times = np.array([0.0, 0.8, 1.5, 3.0, 3.4])
    values = np.random.default_rng(3).uniform(-0.1, 0.1, (5, 3))
    rest = [(1, np.zeros(3)), (2, np.zeros(3))]
    ref = make_interp_spline(times, values, k=5, bc_type=(rest, rest), axis=0)
    traj = Trajectory(times, values, "spline")
    for t in np.concatenate([np.linspace(1e-6, 3.4 - 1e-6, 701), times[1:-1]]):
        s = traj.sample(float(t))
        for got, nu in ((s.value, 0), (s.velocity, 1), (s.acceleration, 2)):
            assert np.allclose(got, ref(t, nu=nu), rtol=0, atol=1e-11), (t, nu)


def test_continuing_starts_from_the_state_and_ends_at_rest():
    """A target taken mid-flight: value, velocity and acceleration go on from the old trajectory
    (no jump in any of them), and the new one arrives at rest at t0 + duration."""
    old = Trajectory(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [0.2, -0.1]]))
    t0 = 0.37
    start = old.sample(t0)
    new = Trajectory.continuing(t0, start, np.array([-0.05, 0.3]), 0.6)
    for a, b in zip(new.sample(t0 + 1e-12), start, strict=False):
        assert np.allclose(a, b, atol=1e-9)
    end = new.sample(t0 + 0.6 - 1e-12)
    assert np.allclose(end.value, [-0.05, 0.3]) and np.allclose(end.velocity, 0, atol=1e-8)
    assert np.allclose(end.acceleration, 0, atol=1e-6)
    late = new.sample(5.0)
    assert np.allclose(late.value, [-0.05, 0.3]) and not late.velocity.any()


def test_columns_of_a_continuing_trajectory_are_its_columns():
    """A pose track splits its trajectory into position and orientation: the parts of a
    `continuing` one are the same quintic's columns (no spline fitted again from rest)."""
    old = Trajectory(np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.4]]))
    t0 = 0.42
    new = Trajectory.continuing(t0, old.sample(t0), np.array([-0.05, 0.3, 0.1]), 0.6)
    part = new.columns(1, 3)
    for t in np.linspace(t0 - 0.1, t0 + 0.7, 41):
        whole, cols = new.sample(float(t)), part.sample(float(t))
        for a, b in zip(whole[:3], cols[:3], strict=True):
            assert np.array_equal(a[1:3], b), t


def test_a_pose_target_taken_mid_flight_goes_on_at_the_same_speed():
    """A frame pose target replaced while moving (a live target) keeps its velocity and
    acceleration, position and orientation alike: no jump in what the solver is asked for."""
    from robotd.solver.tracks.pose import FramePoseTrack

    old = Trajectory(np.array([0.0, 1.0]),
                     np.array([[0.0] * 6, [0.2, -0.1, 0.05, 0.3, 0.0, -0.2]]))
    track = FramePoseTrack("hand", 0, old, relative=False)
    t0, soon = 0.4, 0.4 + 0.002  # soon: the next tick at 500 Hz
    before = track.target(soon)
    track.set_trajectory(Trajectory.continuing(t0, old.sample(t0),
                                               np.array([0.1, 0.1, 0.1, 0.0, 0.0, 0.1]), 0.5))
    after = track.target(soon)
    assert np.linalg.norm(before.velocity) > 0.3
    # what changes within 2 ms is the jerk's doing only: a few mm/s, never the whole speed
    assert np.allclose(after.velocity, before.velocity, atol=0.01)
    assert np.allclose(after.acceleration, before.acceleration, atol=0.5)
