"""Generalised inverses that never divide by a small singular value."""

from __future__ import annotations

import numpy as np


def damped_pinv(a: np.ndarray, eps: float = 1e-2, lam: float = 1e-2
                ) -> tuple[np.ndarray, np.ndarray, int]:
    """Pseudo-inverse for the strict rows, with selective damping of small singular values.

    Singular values s ≥ eps are inverted exactly (the rows are then met exactly); below eps the
    inverse becomes s / (s² + λ(s)²) with λ(s)² = lam² (1 − (s/eps)²), which is continuous at eps
    and stays bounded as s → 0 (a stretched knee). Returns (A^#, the orthogonal projector onto the
    row space of A (rank-truncated), numerical rank)."""
    n = a.shape[1]
    if a.shape[0] == 0:
        return np.zeros((n, 0)), np.zeros((n, n)), 0
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    lam2 = np.where(s < eps, lam**2 * (1.0 - (s / eps) ** 2), 0.0)
    denom = s**2 + lam2
    inv = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0)
    keep = s > _RANK_TOL * max(float(s[0]), 1e-12)
    v_r = vt[keep]
    return (vt.T * inv) @ u.T, v_r.T @ v_r, int(np.sum(keep))


_RANK_TOL = 1e-6  # singular values below this (relative) do not count as constraining


def sr_inverse(s_mat: np.ndarray, k0: float, w0: float) -> tuple[np.ndarray, float, float,
                                                                  np.ndarray]:
    """SR-inverse (Nakamura & Hanafusa 1986): S* = Sᵀ (S Sᵀ + k E)⁻¹ with
    k = k0 (1 − w/w0)² when the manipulability w = sqrt(det(S Sᵀ)) < w0, else 0.

    Computed through the SVD of S (w is the product of its singular values, and zero when S has
    more rows than columns or loses rank). Returns (S*, k, w, projector onto S's row space) —
    the projector (undamped, rank-truncated) defines the null space of the level for the next."""
    m, n = s_mat.shape
    if m == 0:
        return np.zeros((n, 0)), 0.0, 1.0, np.zeros((n, n))
    u, s, vt = np.linalg.svd(s_mat, full_matrices=False)
    w = float(np.prod(s)) if m <= n else 0.0
    k = k0 * (1.0 - w / w0) ** 2 if w < w0 else 0.0
    denom = s**2 + k
    inv = np.divide(s, denom, out=np.zeros_like(s), where=denom > 1e-300)
    star = (vt.T * inv) @ u.T
    keep = s > _RANK_TOL * max(float(s[0]) if len(s) else 0.0, 1e-12)
    v_r = vt[keep]
    return star, k, w, v_r.T @ v_r
