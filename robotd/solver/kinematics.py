"""One kinematics pass per tick: placements, velocities, drift accelerations, Jacobians, CoM.

Every track and contact reads what it needs from this object, so a tick calls Pinocchio's
forward kinematics once (with a = 0, so the stored accelerations are the drift terms J̇v).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Kinematics:
    """Kinematic quantities of (q, v) in a Pinocchio data buffer. Valid until the next `update`."""

    def __init__(self, model: pin.Model):
        self.model = model
        self._data = model.createData()
        self.q = pin.neutral(model)
        self.v = np.zeros(model.nv)
        self._zero = np.zeros(model.nv)
        self._frame_cache: dict[int, tuple] = {}
        self._com: tuple | None = None
        self._stale = False

    @property
    def data(self) -> pin.Data:
        """Pinocchio's data at (q, v) (computed now when `defer` left it for later)."""
        if self._stale:
            self.update(self.q, self.v)
        return self._data

    def update(self, q: np.ndarray, v: np.ndarray) -> Kinematics:
        model, data = self.model, self._data
        self.q, self.v = q, v
        self._stale = False
        pin.forwardKinematics(model, data, q, v, self._zero)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacements(model, data)
        self._frame_cache.clear()
        self._com = None
        return self

    def defer(self, q: np.ndarray, v: np.ndarray) -> Kinematics:
        """Hold (q, v) and compute the kinematics only when something reads them (the native
        solver computes its own: readers after the tick still see this state)."""
        self.q, self.v = q, v
        self._stale = True
        self._frame_cache.clear()
        self._com = None
        return self

    def placement(self, fid: int) -> pin.SE3:
        return self.data.oMf[fid]

    def frame(self, fid: int) -> tuple[np.ndarray, np.ndarray]:
        """(J 6×nv, drift J̇v 6) of a frame, LOCAL_WORLD_ALIGNED, [linear; angular]. The drift
        is the classical acceleration at a = 0 (see METHOD.md: not
        getFrameJacobianTimeVariation, Pinocchio issue #2141)."""
        hit = self._frame_cache.get(fid)
        if hit is None:
            model, data = self.model, self.data
            hit = (pin.getFrameJacobian(model, data, fid, LWA),
                   pin.getFrameClassicalAcceleration(model, data, fid, LWA).vector)
            self._frame_cache[fid] = hit
        return hit

    def twist(self, fid: int) -> np.ndarray:
        """The frame's spatial velocity (6, LOCAL_WORLD_ALIGNED, [linear; angular]) = J v."""
        return pin.getFrameVelocity(self.model, self.data, fid, LWA).vector

    def com(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(c, ċ, J̇_c v, J_c) of the centre of mass in the world frame."""
        if self._com is None:
            model, data = self.model, self.data
            pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, True)
            c, vc, drift = data.com[0].copy(), data.vcom[0].copy(), data.acom[0].copy()
            jac = pin.jacobianCenterOfMass(model, data, False).copy()
            self._com = (c, vc, drift, jac)
        return self._com
