"""Numbers the plots draw: a study's cost curve and one rollout's components."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.dashboard.views import COMPONENTS, RolloutRow

COST_CAP = 2.0
"""What a failed rollout without costs costs the solver (core.study's cost_cap)."""


@dataclass(frozen=True, eq=False)
class CostSeries:
    """Per finished evaluation: its index, relative j_c and the best relative j_c so far."""

    index: np.ndarray
    relative: np.ndarray
    best: np.ndarray
    failed: np.ndarray  # bool

    def __len__(self) -> int:
        return len(self.index)


def relative_cost(row: RolloutRow) -> float:
    """j_c / j_c' of the original; a failure without costs counts as COST_CAP."""
    value = row.relative.get("total")
    return COST_CAP if value is None else float(value)


def cost_series(rollouts: Sequence[RolloutRow]) -> CostSeries:
    """The cost curve of the finished evaluations, in index order.

    Best so far counts successful evaluations only, as the solver's best does.
    """
    rows = sorted((r for r in rollouts if r.finished), key=lambda r: r.index)
    relative = np.array([relative_cost(r) for r in rows], dtype=float)
    failed = np.array([r.state == "failed" for r in rows], dtype=bool)
    best = np.empty(len(rows))
    current = np.inf
    for k, (value, bad) in enumerate(zip(relative, failed, strict=True)):
        if not bad:
            current = min(current, value)
        best[k] = current if np.isfinite(current) else COST_CAP
    index = np.array([r.index for r in rows], dtype=float)
    return CostSeries(index, relative, best, failed)


def components(selected: RolloutRow, original: RolloutRow) -> list[tuple[str, float | None]]:
    """Relative components of `selected` against the original (1.0 = as the original).

    The four of eq. 13 (time averages, as stored), then tracking and goal per task.
    """
    out: list[tuple[str, float | None]] = [(c, selected.relative.get(c)) for c in COMPONENTS]
    for kind in ("tracking", "goal"):
        mine, ref = getattr(selected, kind), getattr(original, kind)
        for task in ref:
            out.append((f"{kind} {task}", _averaged_ratio(mine.get(task), selected.t_end,
                                                          ref[task], original.t_end)))  # fmt: skip
    return out


def _averaged_ratio(value, t_end, reference, t_ref) -> float | None:
    if None in (value, t_end, reference, t_ref) or not (t_end > 0 and t_ref > 0):
        return None
    if reference == 0:
        return 1.0 if value == 0 else None
    return (value / t_end) / (reference / t_ref)


def unit_scaled(thetas, lower, upper) -> np.ndarray:
    """(N, d) thetas as fractions of their box, 0 at `lower`, 1 at `upper` (clipped: a
    parallel-coordinates axis spans the box); an empty axis (lower == upper) puts all at 0.5."""
    x = np.asarray(thetas, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    x = x.reshape(-1, lo.size)
    span = hi - lo
    out = np.full(x.shape, 0.5)
    ok = span > 0
    out[:, ok] = np.clip((x[:, ok] - lo[ok]) / span[ok], 0.0, 1.0)
    return out
