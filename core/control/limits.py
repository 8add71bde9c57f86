"""Joint position and velocity limits as acceleration bounds, for both controllers."""

from __future__ import annotations

import numpy as np

from core.robot.model import RobotModel

LIMIT_HORIZON = 0.05
"""Look-ahead (s) over which joint position and velocity limits bound the acceleration."""


class JointAccelerationBounds:
    """qdd bounds keeping q and qd within their limits over T = LIMIT_HORIZON, written in
    place every tick: position 2 (q_lim - q - qd T) / T^2, velocity (+-qd_max - qd) / T, the
    tighter of the two; past a limit the bounds cross and are kept ordered (never empty).
    The constants are affine maps of (q, qd), lower and upper stacked, computed once."""

    def __init__(self, robot: RobotModel, horizon: float = LIMIT_HORIZON):
        T = self.horizon = horizon
        self._c_q, self._c_v = -2 / T**2, -2 / T
        self._position_limits = np.vstack([robot.lower, robot.upper]) * 2 / T**2
        self._velocity_limits = np.vstack([-robot.velocity_limit, robot.velocity_limit]) / T
        self._P, self._V = np.zeros((2, robot.nj)), np.zeros((2, robot.nj))
        self._a, self._b = np.zeros(robot.nj), np.zeros(robot.nj)

    def write(self, qj: np.ndarray, vj: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        a, b, P, V = self._a, self._b, self._P, self._V
        np.multiply(qj, self._c_q, out=a)
        np.multiply(vj, self._c_v, out=b)
        a += b
        np.add(self._position_limits, a, out=P)
        np.multiply(vj, -1 / self.horizon, out=b)
        np.add(self._velocity_limits, b, out=V)
        np.maximum(P[0], V[0], out=lo)
        np.minimum(P[1], V[1], out=hi)
        np.minimum(lo, hi, out=a)
        np.maximum(lo, hi, out=hi)
        np.copyto(lo, a)
