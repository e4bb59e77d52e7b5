"""Prioritised levels on null-space projectors, by Cholesky on the small Gram matrix when it is
well conditioned (the common case, ~10× cheaper than an SVD here) and by the SVD otherwise.

Level with rows J θ̈ = r in the null space N of the levels above (a the solution so far), in the
scaled variables x with θ̈ = a + D x (D = diag(scale): joints near a range bound cost more, so the
minimum-norm solution moves them less, continuously):
S = J D N, d = r − J a, a ← a + D Sᵀ (S Sᵀ + k E)⁻¹ d, N ← N − Sᵀ (S Sᵀ + k E)⁻¹ S.
Strict levels have k = 0 and damp only singular values below DAMP_EPS (linalg.damped_inverse);
best-effort levels use the SR-inverse's k (linalg.sr_weights).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from robotd.solver.linalg import DAMP_EPS, RANK_TOL, damped_inverse, sr_weights


def _cholesky(g: np.ndarray) -> np.ndarray | None:
    c, info = lapack.dpotrf(g, lower=1, clean=0)
    return c if info == 0 else None


def _cho_solve(c: np.ndarray, b: np.ndarray) -> np.ndarray:
    x, _ = lapack.dpotrs(c, b, lower=1)
    return x


def _min_eig_bound(c: np.ndarray, g: np.ndarray) -> float:
    """An estimate of the smallest eigenvalue of g from its Cholesky factor: LAPACK's estimate of
    ‖g⁻¹‖₁ (dpocon with a unit norm gives 1 / that), so λ_min ≳ 1 / (m ‖g⁻¹‖₁). A tiny pivot
    answers at once (λ_min ≤ L_ii²)."""
    pivot = float(np.min(np.diagonal(c)))
    if pivot * pivot < 1e-12:
        return pivot * pivot
    rcond, _ = lapack.dpocon(c, 1.0, uplo="L")
    return rcond / g.shape[0]


def strict_level(a: np.ndarray, null: np.ndarray | None, jac: np.ndarray, rhs: np.ndarray,
                 scale: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Exact in the null space (small singular values damped; `null` None: no level above).
    Returns (a, N, rank)."""
    m, n = jac.shape
    if null is None:
        null = np.eye(n)
        s_mat = jac * scale
    else:
        s_mat = (jac * scale) @ null
    if m == 0:
        return a, null, 0
    d = rhs - jac @ a
    g = s_mat @ s_mat.T
    c = _cholesky(g)
    if c is not None and _min_eig_bound(c, g) > 4.0 * DAMP_EPS**2:
        x = _cho_solve(c, np.column_stack([d[:, None], s_mat]))
        return a + scale * (s_mat.T @ x[:, 0]), null - s_mat.T @ x[:, 1:], m
    u, sv, vt = np.linalg.svd(s_mat, full_matrices=False)
    inv = damped_inverse(sv)
    keep = sv > RANK_TOL * max(float(sv[0]), 1e-12)
    v_r = vt[keep]
    return a + scale * (vt.T @ (inv * (u.T @ d))), null - v_r.T @ v_r, int(keep.sum())


def best_effort_level(a: np.ndarray, null: np.ndarray, jac: np.ndarray, rhs: np.ndarray,
                      scale: np.ndarray, k0: float, w0: float, need_null: bool
                      ) -> tuple[np.ndarray, np.ndarray | None, float, float]:
    """SR-inverse in the null space. Returns (a, N or None, damping k, manipulability w).

    The null space handed to the next level is that of S itself (the undamped projector
    Sᵀ (S Sᵀ)⁻¹ S), so a lower level never disturbs this one, damped or not."""
    m, n = jac.shape
    if m == 0:
        return a, null, 0.0, 1.0
    s_mat = (jac * scale) @ null
    d = rhs - jac @ a
    g = s_mat @ s_mat.T
    c0 = _cholesky(g) if m <= n else None
    w = float(np.prod(np.diag(c0))) if c0 is not None else 0.0  # sqrt(det(S Sᵀ))
    k = k0 * (1.0 - w / w0) ** 2 if w < w0 else 0.0
    well = c0 is not None and _min_eig_bound(c0, g) > 1e-10
    c = _cholesky(g + k * np.eye(m)) if k > 0 else (c0 if well else None)
    if c is None or (need_null and not well):
        u, sv, vt = np.linalg.svd(s_mat, full_matrices=False)
        inv, k, w = sr_weights(sv, s_mat.shape, k0, w0)
        a = a + scale * (vt.T @ (inv * (u.T @ d)))
        if not need_null:
            return a, None, k, w
        keep = sv > RANK_TOL * max(float(sv[0]), 1e-12)
        v_r = vt[keep]
        return a, null - v_r.T @ v_r, k, w
    a = a + scale * (s_mat.T @ _cho_solve(c, d[:, None])[:, 0])
    if not need_null:
        return a, None, k, w
    return a, null - s_mat.T @ _cho_solve(c0, s_mat), k, w
