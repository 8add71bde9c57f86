"""Black-box solvers behind one ask/tell interface, made by name (seed section 4.3).

``bo`` comes in two presets: ``skopt`` (scikit-optimize's GP with a 4-point start, tcopt's
default) and ``original`` (the authors' code's configuration, core.solvers.bo_original).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from core.solvers.base import Solver
from core.solvers.bo import BayesianOptimization
from core.solvers.bo_original import OriginalBO
from core.solvers.cmaes import CMAES

SOLVERS: dict[str, type[Solver]] = {"cmaes": CMAES, "bo": BayesianOptimization}
BO_PRESETS: dict[str, type[Solver]] = {"skopt": BayesianOptimization, "original": OriginalBO}
DEFAULT_BO_PRESET = "skopt"


def solver_class(name: str, preset: str | None = None) -> type[Solver]:
    """The class behind a solver name (and, for ``bo``, its preset)."""
    if name not in SOLVERS:
        raise ValueError(f"unknown solver {name!r}; valid: {sorted(SOLVERS)}")
    if name != "bo":
        if preset is not None:
            raise ValueError(f"preset applies to bo only, not {name}")
        return SOLVERS[name]
    preset = DEFAULT_BO_PRESET if preset is None else preset
    if preset not in BO_PRESETS:
        raise ValueError(f"unknown bo preset {preset!r}; valid: {sorted(BO_PRESETS)}")
    return BO_PRESETS[preset]


def make_solver(
    name: str,
    lower: np.ndarray,
    upper: np.ndarray,
    x0: np.ndarray,
    seed: int,
    history: Iterable[tuple[np.ndarray, float]] = (),
    **options,
) -> Solver:
    """A solver by name (``preset`` among the options for bo), its state rebuilt from the
    (theta, cost) pairs it was told."""
    cls = solver_class(name, options.pop("preset", None))
    solver = cls(lower, upper, x0, seed, **options)
    solver.replay(history)
    return solver


__all__ = ["BO_PRESETS", "CMAES", "DEFAULT_BO_PRESET", "SOLVERS", "BayesianOptimization",
           "OriginalBO", "Solver", "make_solver", "solver_class"]
