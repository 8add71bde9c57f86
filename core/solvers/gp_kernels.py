"""scikit-learn's Matern kernel for an integer nu, fast: the original BO's nu = 10.

For nu outside {0.5, 1.5, 2.5, inf} scikit-learn evaluates the Matern kernel with scipy's
``kv`` and differentiates it numerically for the hyperparameter search (three evaluations per
gradient). At 50 observations and 10 optimizer restarts that took ~1.3 s a fit. For an integer
nu the Bessel function K_nu follows exactly from K_0 and K_1 by the upward recurrence

    K_{n+1}(r) = K_{n-1}(r) + (2 n / r) K_n(r),

and the length-scale gradient is analytic, from d/dr [r^nu K_nu(r)] = -r^nu K_{nu-1}(r):

    k(r) = 2^(1-nu) / Gamma(nu) r^nu K_nu(r),   r = sqrt(2 nu) d / l,
    dk / dlog(l) = 2^(1-nu) / Gamma(nu) r^(nu+1) K_(nu-1)(r).

The GP around it (fit, marginal likelihood, optimizer, predict) stays scikit-learn's.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.distance import cdist, pdist, squareform
from scipy.special import k0, k1
from sklearn.gaussian_process.kernels import Matern


class IntegerMatern(Matern):
    """``Matern`` with an integer nu >= 1 and one (isotropic) length scale; the same values
    as scikit-learn's, to roundoff, and an analytic gradient."""

    def __init__(self, length_scale=1.0, length_scale_bounds=(1e-5, 1e5), nu=10):
        if nu != int(nu) or nu < 1:
            raise ValueError(f"nu must be an integer >= 1, got {nu}")
        if np.ndim(length_scale) != 0:
            raise ValueError("IntegerMatern takes one (isotropic) length scale")
        super().__init__(length_scale=length_scale, length_scale_bounds=length_scale_bounds,
                         nu=nu)

    def __call__(self, X, Y=None, eval_gradient=False):
        X = np.atleast_2d(X) / self.length_scale
        if Y is not None:
            if eval_gradient:
                raise ValueError("the gradient needs Y = None")
            r = math.sqrt(2 * self.nu) * cdist(X, np.atleast_2d(Y) / self.length_scale)
            return _matern(r, int(self.nu))[0]
        # One triangle of the symmetric matrix (condensed distances), then both.
        value, slope = _matern(math.sqrt(2 * self.nu) * pdist(X), int(self.nu))
        value = squareform(value)
        np.fill_diagonal(value, 1.0)
        if not eval_gradient:
            return value
        if self.hyperparameter_length_scale.fixed:
            return value, np.empty((X.shape[0], X.shape[0], 0))
        return value, squareform(slope)[:, :, np.newaxis]


def _matern(r: np.ndarray, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """k(r) and dk/dlog(l) (see the module docstring); k(0) = 1, its slope 0."""
    zero = r == 0.0
    x = np.where(zero, 1.0, r)
    previous, current = k0(x), k1(x)  # K_0, K_1
    for n in range(1, nu):
        previous, current = current, previous + (2.0 * n / x) * current
    scale = 2.0 ** (1 - nu) / math.gamma(nu)
    power = x**nu
    value = np.where(zero, 1.0, scale * power * current)
    slope = np.where(zero, 0.0, scale * power * x * previous)
    return value, slope
