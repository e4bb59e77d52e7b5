"""The joint torques a solution asks of the servos: inverse dynamics with the contact wrenches.

τ = M θ̈ + h − Σ J_cᵀ λ_c (pin.rnea for M θ̈ + h). On a free-floating robot the base rows of τ
must vanish: Σ J_c,baseᵀ λ_c = rnea_base, six equations for 6 unknowns per contact. With one
contact that fixes its wrench. With more, the split is a weighted minimum norm of the contacts'
wrenches (each at its sole frame, world axes): a contact's moments are scaled by its sole's
radius ρ (per-axis spread of its corners), so a load moves between the feet by their normal
forces as readily as by their ankle moments, and each contact is weighted by its share of the
load, which falls with the ZMP's distance from its sole (Kajita's ratio d_other / (d_1 + d_2)
for two feet): with the ZMP inside one sole that foot carries everything, and a foot with a small
share is asked for a small moment too, so its centre of pressure stays near its sole. Without
the shares a plain minimum norm asks both feet for the same ankle moment, which the lightly
loaded one cannot give. It is not a friction-cone QP. A fixed-base robot's torques are rnea's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robotd.solver.consistency import clamp_into
from robotd.solver.solve import Workspace
from robotd.solver.tracks.contact import ContactTrack

SHARE_EPS = 0.001  # m: the ZMP this near a sole counts as on it


def contact_weights(contacts: Sequence[ContactTrack]) -> np.ndarray:
    """Per contact, the inverse weights of its wrench [f; n] before the shares: 1 for forces, ρ²
    for moments."""
    out = []
    for c in contacts:
        corners = c.contact.polygon
        rho2 = float(np.mean(np.sum((corners - corners.mean(axis=0)) ** 2, axis=1))) / 2.0
        out.append(np.r_[np.ones(3), np.full(3, max(rho2, 1e-6))])
    return np.concatenate(out) if out else np.zeros(0)


def joint_torques(ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                  contacts: Sequence[ContactTrack], winv: np.ndarray | None = None
                  ) -> np.ndarray:
    """τ of every configured joint (joint order, N·m or N) for θ̈ `a` at (q, v) with `contacts`
    carrying the rest; `winv` is `contact_weights(contacts)` when the caller keeps it."""
    return generalized_forces(ws, q, v, a, contacts, winv)[0][ws.idx_v]


def generalized_forces(ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                       contacts: Sequence[ContactTrack], winv: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(τ over all nv velocities, the contacts' wrenches k×6 [f; n] at their sole frames in
    world axes). τ's base rows vanish when the contacts can carry the motion. Reads the contact
    Jacobians from `ws.kin`, updated here unless it already holds this q."""
    tau = pin.rnea(ws.model, ws.dyn, q, v, a)
    if not ws.free or not contacts:
        return tau, np.zeros((0, 6))  # an airborne robot: the base rows cannot be met
    kin = ws.kin if ws.kin.q is q else ws.kin.update(q, v)
    jac = np.vstack([kin.frame(c.frame_id)[0] for c in contacts])  # 6k × nv
    if winv is None:
        winv = contact_weights(contacts)
    if len(contacts) > 1:
        winv = winv * np.repeat(load_shares(kin, contacts, tau[:6]), 6)
    g = jac[:, :6].T  # 6 × 6k: the contacts' wrenches on the base
    gw = g * winv
    lam = winv * (g.T @ np.linalg.solve(gw @ g.T, tau[:6]))
    tau = tau - jac.T @ lam
    return tau, lam.reshape(-1, 6)


def load_shares(kin, contacts: Sequence[ContactTrack], base_wrench: np.ndarray) -> np.ndarray:
    """Each contact's share of the load (sums to 1) from the distances d_i of the ZMP of the
    total contact wrench to the soles (world xy): ∝ Π_{j≠i} (d_j + ε), so a sole the ZMP is on
    takes (nearly) all of it and the shares move continuously as the ZMP crosses between soles.
    Equal shares when the contacts do not push (f_z ≤ 0)."""
    w = kin.data.oMi[1].act(pin.Force(base_wrench))
    f, n = w.linear, w.angular
    k = len(contacts)
    if not f[2] > 1e-9:
        return np.full(k, 1.0 / k)
    dist = np.empty(k)
    for i, c in enumerate(contacts):
        m = kin.placement(c.frame_id)
        corners = m.rotation[:2] @ c.contact.corners.T + m.translation[:2, None]
        z = float(m.translation[2])
        p = np.array([(z * f[0] - n[1]) / f[2], (z * f[1] + n[0]) / f[2]])
        dist[i] = float(np.linalg.norm(p - clamp_into(corners.T, p))) + SHARE_EPS
    prod = np.prod(dist)
    shares = prod / dist
    return shares / shares.sum()
