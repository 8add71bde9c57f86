"""Acceleration tasks: each gives the rows (J, a_des - Jdot v) of ||J qdd + Jdot v - a_des||^2.

Servoing is a feedforward PD on the task reference: a_des = a_ref + kp (x_ref - x) + kd (v_ref - v)
with kd = 2 sqrt(kp) (critical damping) unless given.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from core.control.kinematics import Kinematics
from core.robot.model import Frame, RobotModel


class Task:
    """Common state: weight, gains and the reference (position, velocity, acceleration)."""

    dim: int

    def __init__(self, name: str, weight: float, kp: float, kd: float | None = None):
        self.name, self.weight, self.kp = name, float(weight), float(kp)
        self.kd = 2.0 * math.sqrt(kp) if kd is None else float(kd)
        self.ref_pos = np.zeros(self.dim)
        self.ref_vel = np.zeros(self.dim)
        self.ref_acc = np.zeros(self.dim)

    def set_reference(self, pos, vel=None, acc=None) -> None:
        self.ref_pos[:] = pos
        self.ref_vel[:] = 0.0 if vel is None else vel
        self.ref_acc[:] = 0.0 if acc is None else acc

    def servo(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        return self.ref_acc + self.kp * (self.ref_pos - pos) + self.kd * (self.ref_vel - vel)

    def rows(self, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(J, a_des - Jdot v) for the current tick."""
        raise NotImplementedError

    def position(self, kin: Kinematics) -> np.ndarray:
        raise NotImplementedError


class CoMTask(Task):
    dim = 3

    def rows(self, kin):
        a_des = self.servo(kin.com(), kin.com_velocity())
        return kin.com_jacobian(), a_des - kin.com_drift()

    def position(self, kin):
        return kin.com().copy()


class FramePositionTask(Task):
    """Position of a point on a link (e.g. 5 cm along x of `r_hand`), optionally some axes only."""

    def __init__(self, robot: RobotModel, frame: Frame, weight, kp, kd=None, axes=(0, 1, 2),
                 name: str | None = None):
        self.dim = len(axes)
        super().__init__(name or frame.name, weight, kp, kd)
        self.frame_id = robot.add_frame(frame)
        self.axes = np.array(axes)

    def rows(self, kin):
        jac = kin.jacobian(self.frame_id)[:3][self.axes]
        vel = kin.velocity(self.frame_id).linear[self.axes]
        a_des = self.servo(self.position(kin), vel)
        return jac, a_des - kin.drift(self.frame_id).linear[self.axes]

    def position(self, kin):
        return kin.placement(self.frame_id).translation[self.axes].copy()


class FrameOrientationTask(Task):
    """Orientation of a link; the reference is a rotation matrix, errors are log3 in the world."""

    dim = 3

    def __init__(self, robot: RobotModel, frame: Frame, weight, kp, kd=None):
        super().__init__(f"{frame.name}:orientation", weight, kp, kd)
        self.frame_id = robot.add_frame(frame)
        self.ref_rotation = np.eye(3)

    def set_reference(self, rotation, vel=None, acc=None) -> None:
        self.ref_rotation = np.array(rotation, float)
        super().set_reference(np.zeros(3), vel, acc)

    def rows(self, kin):
        rotation = kin.placement(self.frame_id).rotation
        error = pin.log3(self.ref_rotation @ rotation.T)
        omega = kin.velocity(self.frame_id).angular
        a_des = self.ref_acc + self.kp * error + self.kd * (self.ref_vel - omega)
        return kin.jacobian(self.frame_id)[3:], a_des - kin.drift(self.frame_id).angular

    def position(self, kin):
        return kin.placement(self.frame_id).rotation.copy()


class PostureTask(Task):
    """Joint posture: J selects the joints, so its rows are constant."""

    def __init__(self, robot: RobotModel, weight, kp, kd=None):
        self.dim = robot.nj
        super().__init__("posture", weight, kp, kd)
        self._jacobian = np.hstack([np.zeros((robot.nj, 6)), np.eye(robot.nj)])

    def rows(self, kin):
        return self._jacobian, self.servo(kin.q[7:], kin.v[6:])

    def position(self, kin):
        return kin.q[7:].copy()
