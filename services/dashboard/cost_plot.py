"""The cost curve of a study (uPlot): relative j_c per evaluation, best so far, the 1.0 line."""

from __future__ import annotations

import numpy as np
import viser

from services.dashboard.series import CostSeries

SERIES = (
    {"label": "evaluation"},
    {"label": "relative j_c", "stroke": "rgb(31,119,180)", "width": 0,
     "points": {"show": True, "size": 7, "fill": "rgb(31,119,180)"}},
    {"label": "best so far", "stroke": "rgb(46,160,67)", "width": 2,
     "points": {"show": False}},
    {"label": "original", "stroke": "rgb(90,90,90)", "width": 1, "dash": [6, 4],
     "points": {"show": False}},
)  # fmt: skip


def plot_data(series: CostSeries) -> tuple[np.ndarray, ...]:
    """uPlot columns: x, relative j_c, best so far, the constant 1.0 (at least two points)."""
    if len(series) == 0:
        x = np.array([0.0, 1.0])
        return x, np.ones(2), np.ones(2), np.ones(2)
    x, rel, best = series.index, series.relative, series.best
    if len(x) == 1:  # uPlot needs two x values to draw a scale
        x, rel, best = np.r_[x, x + 1], np.r_[rel, rel], np.r_[best, best]
    return x, rel, best, np.ones(len(x))


class CostPlot:
    """One uPlot chart in a client's panel; `update` replaces its data."""

    def __init__(self, gui: viser.GuiApi):
        self.handle = gui.add_uplot(
            plot_data(CostSeries(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool))),
            SERIES,
            title="Relative cost j_c / j_c' (log scale)",
            scales={"x": {"time": False, "auto": True}, "y": {"distr": 3, "log": 10}},
            axes=({"label": "evaluation"}, {"label": "j_c / j_c'"}),
            aspect=1.25,
        )

    def update(self, series: CostSeries) -> None:
        self.handle.data = plot_data(series)
