"""Acceleration tasks: each gives the rows (J, a_des - Jdot v) of ||J qdd + Jdot v - a_des||^2.

Servoing is a feedforward PD on the task reference: a_des = a_ref + kp (x_ref - x) + kd (v_ref - v)
with kd = 2 sqrt(kp) (critical damping) unless given.

A task `measure`s J, x and Jdot v into arrays it is handed (its velocity is J v); the
controller hands it views of its stacked buffers and servos every task in one vectorised
expression (a tick has no time for per-task numpy temporaries). `rows` gives the same rows for
one task on its own.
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
    selection: slice | None = None
    """Set when J only selects entries of v (the posture): the controller then adds the
    weight to the QP's diagonal instead of multiplying J out, and passes J=None to measure."""

    def __init__(self, name: str, weight: float, kp: float, kd: float | None = None):
        self.name, self.weight, self.kp = name, float(weight), float(kp)
        self.kd = 2.0 * math.sqrt(kp) if kd is None else float(kd)
        self.reference = np.zeros((3, self.dim))
        """Rows: position, velocity, acceleration; ref_pos, ref_vel and ref_acc are its rows."""
        self.ref_pos, self.ref_vel, self.ref_acc = self.reference

    def set_reference(self, pos, vel=None, acc=None) -> None:
        self.ref_pos[:] = pos
        self.ref_vel[:] = 0.0 if vel is None else vel
        self.ref_acc[:] = 0.0 if acc is None else acc

    def servo(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        return self.ref_acc + self.kp * (self.ref_pos - pos) + self.kd * (self.ref_vel - vel)

    def measure(self, kin: Kinematics, J, x: np.ndarray, drift: np.ndarray) -> None:
        """Write this tick's J (dim x nv), position x and drift Jdot v."""
        raise NotImplementedError

    def rows(self, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(J, a_des - Jdot v) for the current tick."""
        J = np.zeros((self.dim, kin.nv))
        x, drift = np.zeros(self.dim), np.zeros(self.dim)
        if self.selection is None:
            self.measure(kin, J, x, drift)
        else:
            self.measure(kin, None, x, drift)
            J[:, self.selection] = np.eye(self.dim)
        return J, self.servo(x, J @ kin.v) - drift

    def position(self, kin: Kinematics) -> np.ndarray:
        raise NotImplementedError


class CoMTask(Task):
    dim = 3

    def measure(self, kin, J, x, drift):
        J[:] = kin.com_jacobian()
        x[:] = kin.com()
        drift[:] = kin.com_drift()

    def position(self, kin):
        return kin.com().copy()


class FramePositionTask(Task):
    """Position of a point on a link (e.g. 5 cm along x of `r_hand`), optionally some axes only."""

    def __init__(self, robot: RobotModel, frame: Frame, weight, kp, kd=None, axes=(0, 1, 2),
                 name: str | None = None):
        self.dim = len(axes)
        super().__init__(name or frame.name, weight, kp, kd)
        self.frame_id = robot.add_frame(frame)
        axes = tuple(axes)
        contiguous = axes == tuple(range(axes[0], axes[0] + len(axes)))
        self.axes = slice(axes[0], axes[0] + len(axes)) if contiguous else np.array(axes)

    def measure(self, kin, J, x, drift):
        axes = self.axes
        J[:] = kin.jacobian(self.frame_id)[axes]
        x[:] = kin.placement(self.frame_id).translation[axes]
        drift[:] = kin.drift(self.frame_id).linear[axes]

    def position(self, kin):
        return kin.placement(self.frame_id).translation[self.axes].copy()


class FrameOrientationTask(Task):
    """Orientation of a link; the reference is a rotation matrix, errors are log3 in the world.

    Its measured "position" is minus the error and its reference position zero, so the common
    PD gives kp log3(R_ref R^T).
    """

    dim = 3

    def __init__(self, robot: RobotModel, frame: Frame, weight, kp, kd=None):
        super().__init__(f"{frame.name}:orientation", weight, kp, kd)
        self.frame_id = robot.add_frame(frame)
        self.ref_rotation = np.eye(3)

    def set_reference(self, rotation, vel=None, acc=None) -> None:
        self.ref_rotation = np.array(rotation, float)
        super().set_reference(np.zeros(3), vel, acc)

    def measure(self, kin, J, x, drift):
        J[:] = kin.jacobian(self.frame_id)[3:]
        np.negative(pin.log3(self.ref_rotation @ kin.placement(self.frame_id).rotation.T), out=x)
        drift[:] = kin.drift(self.frame_id).angular

    def position(self, kin):
        return kin.placement(self.frame_id).rotation.copy()


class PostureTask(Task):
    """Joint posture: J selects the joints, so it is constant (a selection of v)."""

    def __init__(self, robot: RobotModel, weight, kp, kd=None):
        self.dim = robot.nj
        super().__init__("posture", weight, kp, kd)
        self.selection = slice(6, robot.nv)

    def measure(self, kin, J, x, drift):
        x[:] = kin.q[7:]
        drift[:] = 0.0

    def position(self, kin):
        return kin.q[7:].copy()
