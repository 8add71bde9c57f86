"""Colours shared by the plots and the scene: cases (the seed's Fig. 3a) and costs."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

RGB = tuple[int, int, int]

CASE_COLORS: dict[str, RGB] = {
    "reachable": (46, 160, 67),  # green
    "possibly_reachable": (245, 140, 20),  # orange
    "unreachable": (214, 39, 40),  # red
}
UNKNOWN: RGB = (150, 150, 150)  # a study not finished yet
FAILED: RGB = (60, 60, 60)
ORIGINAL: RGB = (140, 140, 140)
SOLVER_COLORS: dict[str, RGB] = {"bo": (31, 119, 180), "cmaes": (148, 103, 189)}

_COST_STOPS = np.array([(26, 152, 80), (250, 210, 60), (214, 39, 40)], dtype=float)


def case_color(case: str | None) -> RGB:
    return CASE_COLORS.get(case or "", UNKNOWN)


def solver_color(solver: str) -> RGB:
    return SOLVER_COLORS.get(solver, (90, 90, 90))


def cost_color(relative: float | None) -> RGB:
    """Green below the original (relative < 1), yellow at 1, red at 2 and above (log scale)."""
    if relative is None or not np.isfinite(relative) or relative <= 0:
        return FAILED
    s = float(np.clip(np.log2(relative), -1.0, 1.0)) + 1.0  # 0 .. 2
    k = min(int(s), 1)
    rgb = _COST_STOPS[k] + (s - k) * (_COST_STOPS[k + 1] - _COST_STOPS[k])
    return tuple(int(round(v)) for v in rgb)


def cost_colors(relatives: Iterable[float | None]) -> np.ndarray:
    """(N, 3) uint8 colours of `cost_color`, for point clouds."""
    colors = [cost_color(r) for r in relatives]
    return np.array(colors, dtype=np.uint8).reshape(-1, 3)


def css(rgb: RGB, alpha: float | None = None) -> str:
    if alpha is None:
        return f"rgb({rgb[0]},{rgb[1]},{rgb[2]})"
    return f"rgba({rgb[0]},{rgb[1]},{rgb[2]},{alpha})"


TASK_COLORS: dict[str, RGB] = {"com": (31, 119, 180), "r_hand": (120, 50, 170),
                               "l_hand": (170, 60, 130)}  # fmt: skip
"""A spec's waypoints: the CoM's and right hand's as their paths (services.dashboard.actor)."""
OTHER_TASK: RGB = (0, 140, 130)


def task_color(task: str) -> RGB:
    return TASK_COLORS.get(task, OTHER_TASK)
