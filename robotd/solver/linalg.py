"""Generalised inverses that never divide by a small singular value, on singular values."""

from __future__ import annotations

import numpy as np

RANK_TOL = 1e-6  # singular values below this (relative to the largest) do not constrain
DAMP_EPS = 1e-2  # strict rows: singular values below this are damped …
DAMP_LAMBDA = 1e-2  # … with at most this damping


def damped_inverse(s: np.ndarray, eps: float = DAMP_EPS, lam: float = DAMP_LAMBDA) -> np.ndarray:
    """Inverse singular values for the strict rows, with selective damping of small ones.

    s ≥ eps is inverted exactly (the rows are then met exactly); below eps the inverse becomes
    s / (s² + λ(s)²) with λ(s)² = lam² (1 − (s/eps)²), which is continuous at eps and stays
    bounded as s → 0 (a stretched knee)."""
    lam2 = np.where(s < eps, lam**2 * (1.0 - (s / eps) ** 2), 0.0)
    denom = s * s + lam2
    return np.divide(s, denom, out=np.zeros_like(s), where=denom > 0)


def sr_weights(s: np.ndarray, shape: tuple[int, int], k0: float, w0: float
               ) -> tuple[np.ndarray, float, float]:
    """SR-inverse (Nakamura & Hanafusa 1986) on the singular values of S:
    S* = Sᵀ (S Sᵀ + k E)⁻¹ = V diag(s / (s² + k)) Uᵀ, with k = k0 (1 − w/w0)² when the
    manipulability w = sqrt(det(S Sᵀ)) = Π s < w0, else 0 (w = 0 when S has more rows than
    columns). Returns (inverse singular values, k, w)."""
    m, n = shape
    w = float(np.prod(s)) if m <= n else 0.0
    k = k0 * (1.0 - w / w0) ** 2 if w < w0 else 0.0
    denom = s * s + k
    return np.divide(s, denom, out=np.zeros_like(s), where=denom > 1e-300), k, w


def damped_pinv(a: np.ndarray) -> np.ndarray:
    """A^# with `damped_inverse` (for tests and offline use)."""
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    return (vt.T * damped_inverse(s)) @ u.T


def sr_inverse(a: np.ndarray, k0: float, w0: float) -> np.ndarray:
    """S* with `sr_weights` (for tests and offline use)."""
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    inv, _, _ = sr_weights(s, a.shape, k0, w0)
    return (vt.T * inv) @ u.T
