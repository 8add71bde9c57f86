"""Centroidal momentum servo of the seed's section 2 (eq. 4-7), with the help of a support.

H = (m xd, H_omega) is the momentum at the CoM in world axes (Pinocchio's `hg`). For a CoM
reference (x_d, xd_d, xdd_d) the desired momentum is H_d = (m xd_d, 0), the error
H~ = H - H_d and its integral I~ = (m (x - x_d), 0): exact for the linear part; the angular
part's integral is left out (H_omega is only damped, with its own gain), so nothing winds up.

    Hdot* = Hdot_d - k_d H~ - k_p I~                  (eq. 4's servo)
    V     = |H~|^2 / 2 + k_p |I~|^2 / 2               (eq. 4)
    f_support = alpha H~par + beta H~perp,  H~par = H~ / |H~|,  alpha = H~ . f_support / |H~|
                                                      (eq. 5a-5c)
    Hdot* += alpha H~par  when alpha <= 0             (eq. 6: help along the motion is kept)
"""

from __future__ import annotations

import numpy as np


def decompose(f_support: np.ndarray, error: np.ndarray) -> tuple[float, np.ndarray]:
    """(alpha, H~par) of eq. 5b-5c; alpha = 0 and a zero direction when H~ = 0."""
    norm = float(np.linalg.norm(error))
    if norm == 0.0:
        return 0.0, np.zeros_like(error, dtype=float)
    parallel = error / norm
    return float(parallel @ f_support), parallel


def helping_part(alpha: float, parallel: np.ndarray) -> np.ndarray:
    """The term eq. 6 adds to Hdot*, from decompose()'s (alpha, H~par): alpha H~par if
    alpha <= 0 (along the motion), else 0."""
    return alpha * parallel if alpha <= 0.0 else np.zeros_like(parallel)


class CentroidalServo:
    """Hdot* of eq. 6 for a CoM reference; keeps this tick's H~, I~, alpha and V (eq. 4)."""

    def __init__(self, mass: float, kp: float, kd: float, kd_angular: float):
        self.mass, self.kp = float(mass), float(kp)
        self.exploit_support = True
        """False: eq. 4's servo alone, the support wholly cancelled (the seed's eq. 5 case)."""
        self._kd = np.r_[np.full(3, kd), np.full(3, kd_angular)]
        self.error = np.zeros(6)
        self.integral = np.zeros(6)
        self.alpha = 0.0
        self.lyapunov = 0.0

    def rate(self, momentum: np.ndarray, com: np.ndarray, reference: np.ndarray,
             f_support: np.ndarray) -> np.ndarray:
        """Hdot* (6) from H, the CoM x and its reference rows (x_d, xd_d, xdd_d)."""
        m = self.mass
        x_d, xd_d, xdd_d = reference
        error, integral = self.error, self.integral
        np.copyto(error, momentum)
        error[:3] -= m * xd_d
        integral[:3] = m * (com - x_d)
        self.alpha, parallel = decompose(f_support, error)
        self.lyapunov = 0.5 * (error @ error + self.kp * integral @ integral)
        nominal = -self._kd * error - self.kp * integral
        nominal[:3] += m * xdd_d
        if self.exploit_support:
            nominal += helping_part(self.alpha, parallel)
        return nominal
