"""Black-box solvers behind one ask/tell interface, made by name (seed section 4.3)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from core.solvers.base import Solver
from core.solvers.bo import BayesianOptimization
from core.solvers.cmaes import CMAES

SOLVERS: dict[str, type[Solver]] = {"cmaes": CMAES, "bo": BayesianOptimization}


def make_solver(
    name: str,
    lower: np.ndarray,
    upper: np.ndarray,
    x0: np.ndarray,
    seed: int,
    history: Iterable[tuple[np.ndarray, float]] = (),
    **options,
) -> Solver:
    """A solver by name, its state rebuilt from the (theta, cost) pairs it was told."""
    if name not in SOLVERS:
        raise ValueError(f"unknown solver {name!r}; valid: {sorted(SOLVERS)}")
    solver = SOLVERS[name](lower, upper, x0, seed, **options)
    solver.replay(history)
    return solver


__all__ = ["CMAES", "SOLVERS", "BayesianOptimization", "Solver", "make_solver"]
