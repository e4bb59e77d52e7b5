"""The inverses at a singularity: exact where well conditioned, bounded where not."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from robotd.solver.linalg import DAMP_EPS, damped_pinv, sr_inverse


def test_damped_pinv_is_exact_when_well_conditioned():
    a = np.random.default_rng(0).normal(size=(6, 10))
    assert np.allclose(damped_pinv(a), np.linalg.pinv(a))


@given(st.floats(0.0, 1.0))
def test_damped_pinv_never_divides_by_a_small_singular_value(s):
    a = np.diag([1.0, s])
    inv = damped_pinv(a)
    assert np.all(np.isfinite(inv))
    assert abs(inv[1, 1]) <= 1.0 / DAMP_EPS + 1e-9  # continuous at eps, → 0 as s → 0
    if s >= DAMP_EPS:
        assert np.isclose(inv[1, 1], 1 / s)


@given(st.floats(0.0, 1e-2))
def test_sr_inverse_gain_is_bounded_near_a_singularity(s):
    """A stretched limb: S loses rank; S* stays below 1 / (2 sqrt(k)) with k → k0."""
    k0, w0 = 1e-2, 1e-3
    star = sr_inverse(np.array([[1.0, 0.0], [0.0, s]]), k0, w0)
    w = s  # manipulability = product of the singular values
    k = k0 * (1 - w / w0) ** 2 if w < w0 else 0.0
    assert np.all(np.isfinite(star))
    if k > 0:
        assert abs(star[1, 1]) <= 1 / (2 * np.sqrt(k)) + 1e-9


def test_sr_inverse_is_the_pseudo_inverse_away_from_singularities():
    a = np.array([[1.0, 0.2], [0.1, 0.9]])  # w = det = 0.88 > w0
    assert np.allclose(sr_inverse(a, 1e-2, 1e-3), np.linalg.inv(a))
