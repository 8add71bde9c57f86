"""The one place that maps MuJoCo state to Pinocchio state and back.

Free joints differ: MuJoCo's qpos holds the base quaternion as (w, x, y, z) and its qvel the
base linear velocity in the world frame with the angular velocity in the base frame;
Pinocchio's q holds (x, y, z, w) and its v both velocities in the base frame. Joint order
differs too (URDF tree order against Pinocchio's depth-first order), so joints map by name.
"""

from __future__ import annotations

import mujoco
import numpy as np

from core.robot.model import RobotModel


class StateMap:
    def __init__(self, robot: RobotModel, model: mujoco.MjModel):
        joints = [model.joint(name) for name in robot.joint_names]
        self.qpos_index = np.array([j.qposadr[0] for j in joints])
        self.dof_index = np.array([j.dofadr[0] for j in joints])
        self.nq, self.nv = robot.nq, robot.nv
        self._rotation = np.zeros(9)
        self._base_rotation = self._rotation.reshape(3, 3)
        # Every entry of q and v gathered at once: the base position, the quaternion reordered
        # to (x, y, z, w), the joints; the base velocity is then rotated into the base frame.
        self.q_from_qpos = np.r_[0, 1, 2, 4, 5, 6, 3, self.qpos_index]
        self.v_from_qvel = np.r_[0:6, self.dof_index]

    def to_pinocchio(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = qpos[self.q_from_qpos]
        v = qvel[self.v_from_qvel]
        mujoco.mju_quat2Mat(self._rotation, qpos[3:7])
        np.matmul(self._base_rotation.T, qvel[:3], out=v[:3])
        return q, v

    def to_mujoco(self, q: np.ndarray, v: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Write Pinocchio (q, v) into MuJoCo's qpos and qvel arrays, in place."""
        qpos[:3] = q[:3]
        qpos[3] = q[6]
        qpos[4:7] = q[3:6]
        qpos[self.qpos_index] = q[7:]
        mujoco.mju_quat2Mat(self._rotation, qpos[3:7])
        qvel[:3] = self._rotation.reshape(3, 3) @ v[:3]
        qvel[3:6] = v[3:6]
        qvel[self.dof_index] = v[6:]
