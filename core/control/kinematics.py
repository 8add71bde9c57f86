"""Per-tick rigid-body quantities, computed once and shared by every task and contact.

One tick: `computeAllTerms` (M, h = C v + g, joint Jacobians, CoM and its Jacobian), then one
forward pass with zero acceleration so that frame and CoM accelerations give the drift terms
Jdot v of the acceleration tasks `J qdd + Jdot v`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from core.robot.model import RobotModel

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Kinematics:
    def __init__(self, robot: RobotModel):
        self.model = robot.model
        self.data = self.model.createData()
        self.nv = robot.nv
        self.damping = robot.damping
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.nv)
        self._zero = np.zeros(self.nv)
        self.M = np.zeros((self.nv, self.nv))
        self.h = np.zeros(self.nv)
        rows, cols = np.tril_indices(self.nv, -1)
        self._lower = rows * self.nv + cols
        self._upper = cols * self.nv + rows

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        m, d = self.model, self.data
        self.q, self.v = q, v
        pin.computeAllTerms(m, d, q, v)
        pin.centerOfMass(m, d, q, v, self._zero)  # zero-acceleration pass: drift terms
        pin.updateFramePlacements(m, d)
        np.copyto(self.M, d.M)  # crba fills the upper triangle only
        flat = self.M.reshape(-1)
        flat[self._lower] = flat[self._upper]
        np.copyto(self.h, d.nle)
        self.h[6:] += self.damping * v[6:]  # the simulator's joint damping, modelled

    # CoM -------------------------------------------------------------------------------------
    def com(self) -> np.ndarray:
        return self.data.com[0]

    def com_velocity(self) -> np.ndarray:
        return self.data.vcom[0]

    def com_jacobian(self) -> np.ndarray:
        return self.data.Jcom

    def com_drift(self) -> np.ndarray:
        return self.data.acom[0]

    # Frames ----------------------------------------------------------------------------------
    def placement(self, frame_id: int) -> pin.SE3:
        return self.data.oMf[frame_id]

    def jacobian(self, frame_id: int, reference=WORLD_ALIGNED) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, frame_id, reference)

    def velocity(self, frame_id: int, reference=WORLD_ALIGNED) -> pin.Motion:
        return pin.getFrameVelocity(self.model, self.data, frame_id, reference)

    def drift(self, frame_id: int, reference=WORLD_ALIGNED) -> pin.Motion:
        """Jdot v of the frame: its classical acceleration when qdd = 0."""
        return pin.getFrameClassicalAcceleration(self.model, self.data, frame_id, reference)
