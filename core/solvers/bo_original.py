"""Bayesian optimisation as the authors' code configured it (preset ``original``).

Read from rlober/ra-l_2017, ``task_optim/solvers/bayes_opt_solver.py`` and the reaching sweep
script ``rand_right_hand_target_tests.py`` (its ``par`` = 10):

- observations start with the original waypoint alone (relative cost 1.0), no initial design;
- a scikit-learn GP, kernel 0.5 * Matern(length_scale=1000, bounds (0.1, 1e8), nu=10) on theta
  scaled to [0, 1] in the box, 10 optimizer restarts, no noise term, no target normalisation;
- LCB(x) = mean(x) - par * sqrt(std(x)), as the code computed it (the square root of the
  predicted standard deviation), minimised by pycma from a uniform random start in the unit box
  (sigma0 0.8, box bounds, at most 10000 evaluations, one restart);
- the study stops from the 5th evaluation as soon as the point just evaluated lies within psi
  of the incumbent before it (``stop_checks_evaluated``), else after 50 evaluations.

Every random draw (GP restarts, the start point, pycma's samples) comes from one RandomState
seeded by (seed, number of observations): an ask is a function of the told history, so a
study rebuilt from its rows asks what the live one asked.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import cma
import numpy as np
from scipy.linalg import solve_triangular
from sklearn.gaussian_process import GaussianProcessRegressor

from core.solvers.base import Solver
from core.solvers.bo import BLAS
from core.solvers.gp_kernels import IntegerMatern

PAR = 10.0
"""LCB exploration weight of the reaching sweep (the class's own default was 1.0)."""
ACQ_SIGMA0, ACQ_MAX_EVALS, ACQ_RESTARTS = 0.8, 10000, 1
GP_RESTARTS = 10


def original_kernel():
    """0.5 * Matern(length_scale=1000, length_scale_bounds=(0.1, 1e8), nu=10)."""
    return 0.5 * IntegerMatern(length_scale=1000.0, length_scale_bounds=(1e-1, 1e8), nu=10)


def fit_gp(x_unit: np.ndarray, y: np.ndarray, rng: np.random.RandomState):
    """The original's GP fitted to (theta in the unit box, capped relative cost)."""
    gp = GaussianProcessRegressor(original_kernel(), n_restarts_optimizer=GP_RESTARTS,
                                  random_state=rng)
    return gp.fit(x_unit, y)


def lower_confidence_bound(gp, points) -> np.ndarray:
    """LCB = mean - par * sqrt(std), the square root as the original code took it.

    mean = k*^T alpha and std^2 = k(x, x) - |L^-1 k*|^2 (negatives set to 0), computed from the
    fitted GP with the operations of scikit-learn's ``predict`` (so the same values, bit for
    bit; no target normalisation to undo) but without its per-call input validation, which was
    most of the time of an ask's 10000 evaluations.
    """
    x = np.atleast_2d(np.asarray(points, dtype=float))
    k_trans = gp.kernel_(x, gp.X_train_)
    v = solve_triangular(gp.L_, k_trans.T, lower=True, check_finite=False)
    variance = gp.kernel_.diag(x).copy()
    variance -= np.einsum("ij,ji->i", v.T, v)
    variance[variance < 0] = 0.0
    return k_trans @ gp.alpha_ - PAR * np.sqrt(np.sqrt(variance))


class OriginalBO(Solver):
    """One point an ask, the next minimum of the LCB of a GP fitted to every observation."""

    preset = "original"
    stop_checks_evaluated = True
    stop_from = 5

    def __init__(self, lower: np.ndarray, upper: np.ndarray, x0: np.ndarray, seed: int,
                 batch_size: int = 1) -> None:
        super().__init__(lower, upper, x0, seed)
        if batch_size != 1:
            raise ValueError(f"the original BO asks one point at a time, not batches of "
                             f"{batch_size}")
        self._x: list[np.ndarray] = []
        self._y: list[float] = []

    @property
    def batch_size(self) -> int:
        return 1

    @property
    def n_observations(self) -> int:
        return len(self._y)

    def tell(self, thetas: Sequence[np.ndarray], costs: Sequence[float]) -> None:
        """Add observations; any points of the box, asked or not (e.g. the original)."""
        x, y = self._checked(thetas, costs)
        self._x.extend(x)
        self._y.extend(y.tolist())

    def ask(self, n: int | None = None) -> list[np.ndarray]:
        if n not in (None, 1):
            raise ValueError(f"the original BO asks one point at a time, not {n}")
        if not self._y:
            return [self.x0.copy()]
        rng = self.random_state()
        with warnings.catch_warnings(), BLAS.limit(limits=1):
            # Hyperparameters at their bounds and non-converged restarts warn: expected.
            warnings.simplefilter("ignore")
            gp = fit_gp(self._to_unit(np.array(self._x)), np.array(self._y), rng)
            start = rng.rand(self.lower.size)
            options = {"bounds": [0.0, 1.0], "maxfevals": ACQ_MAX_EVALS, "verbose": -9,
                       "seed": np.nan, "randn": rng.randn,  # nan: the global generator untouched
                       "signals_filename": ""}  # no file to look for every iteration

            def lcb(points: list[np.ndarray]) -> list[float]:
                return lower_confidence_bound(gp, points).tolist()

            best = cma.fmin(None, start, ACQ_SIGMA0, options, restarts=ACQ_RESTARTS,
                            parallel_objective=lcb)[0]
        unit = start if best is None else best
        # Clipped in real units: lower + 1.0 * (upper - lower) can exceed upper by roundoff.
        return [np.clip(self.lower + unit * (self.upper - self.lower), self.lower, self.upper)]

    def _to_unit(self, x: np.ndarray) -> np.ndarray:
        return (x - self.lower) / (self.upper - self.lower)

    def random_state(self) -> np.random.RandomState:
        """The generator of the next ask: seeded by (seed, number of observations)."""
        return np.random.RandomState(
            np.random.SeedSequence([self.seed, len(self._y)]).generate_state(1)[0])
