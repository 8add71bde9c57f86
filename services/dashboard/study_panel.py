"""The study part of the control panel: title, cost curve, rollout picker, components, thetas.

A theta of three coordinates is drawn in the scene (its box and the evaluated thetas); any
other length, here, as parallel coordinates of every evaluated theta coloured by its cost."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from core.costs import CostConvention
from services.dashboard.charts import Bar, Line, bar_chart, parallel_coordinates, table
from services.dashboard.colors import FAILED, cost_color
from services.dashboard.cost_plot import CostPlot
from services.dashboard.series import components, cost_series, relative_cost
from services.dashboard.specs import free_parameters
from services.dashboard.views import RolloutRow, StudyView
from services.dashboard.widgets import Choice

BEST_BG = "rgba(46,160,67,0.18)"
SELECTED_BG = "rgba(31,119,180,0.22)"


def rollout_label(row: RolloutRow, best_index: int | None) -> str:
    tags = [f"#{row.index}"]
    if row.index == 0:
        tags.append("original")
    if row.index == best_index:
        tags.append("best")
    if row.state == "done":
        tags.append(f"{relative_cost(row):.3f}")
    else:
        tags.append(row.state)
    return " · ".join(tags)


def study_summary(study: StudyView) -> str:
    finished = sum(r.finished for r in study.rollouts)
    budget = "?" if study.budget is None else study.budget
    preset = f" ({study.bo_preset})" if study.bo_preset else ""
    lines = [f"**{study.scenario}** · solver **{study.solver}**{preset} · **{study.state}** · "
             f"{finished}/{budget} evaluations",
             CostConvention(study.cost_convention, study.cost_weights).describe(),
             f"owner **{study.owner}** · priority {study.priority}"]  # fmt: skip
    if study.target is not None:
        lines.append("target (" + ", ".join(f"{v:.3f}" for v in study.target) + ") m")
    if study.spec is not None:
        lines.append(spec_summary(study))
    if study.case:
        lines.append(f"case: **{study.case.replace('_', ' ')}**")
    if study.support:
        lines.append("with external support")
    if study.reason:
        lines.append(study.reason)
    return "  \n".join(lines)


def spec_summary(study: StudyView) -> str:
    """A spec study's line: its name, theta's parameters and the finish rule."""
    spec = study.spec or {}
    free = [(name, len(p.get("original") or ())) for name, p in free_parameters(spec)]
    params = ", ".join(name if size == 1 else f"{name} ({size})" for name, size in free)
    line = (f"spec *{spec.get('name', 'spec')}* · theta: {study.theta_size} "
            f"coordinates ({params})")  # fmt: skip
    finish = spec.get("finish")
    if finish:
        point = finish.get("point")
        where = point if isinstance(point, str) else "(" + ", ".join(map(str, point)) + ")"
        line += f" · finish: {finish.get('task')} within {finish.get('radius')} m of {where}"
    return line


def components_chart(study: StudyView, index: int) -> str:
    row, original = study.rollout(index), study.rollout(0)
    if row is None or original is None or row.state != "done" or original.state != "done":
        return "<p style='font-size:12px'>No costs for this rollout.</p>"
    bars = [Bar(name, value, cost_color(value)) for name, value in components(row, original)]
    return bar_chart([("", bars)], title=f"Components of #{index} / original",
                     reference=1.0, reference_label="original = 1")  # fmt: skip


def theta_table(study: StudyView, selected: int | None) -> str:
    rows, highlight = [], {}
    for k, r in enumerate(study.rollouts):
        rel = f"{relative_cost(r):.3f}" if r.state == "done" else r.state
        rows.append([str(r.index), *(f"{v:.3f}" for v in r.theta), rel])
        if r.index == selected:
            highlight[k] = SELECTED_BG
        elif r.index == study.best_index:
            highlight[k] = BEST_BG
    return table(("#", *study.theta_names, "j_c/j_c'"), rows, highlight)


def parallel_lines(study: StudyView, selected: int | None) -> list[Line]:
    """A line per finished evaluation, coloured by its relative cost (failed: dark grey)."""
    lines = []
    for r in study.rollouts:
        if not r.finished or len(r.theta) != study.theta_size:
            continue
        done = r.state == "done"
        color = cost_color(relative_cost(r)) if done else FAILED
        label = f"#{r.index} · " + (f"{relative_cost(r):.3f}" if done else r.state)
        lines.append(Line(r.theta, color, label, r.index == selected))
    return lines


def theta_chart(study: StudyView, selected: int | None) -> str:
    """Parallel coordinates of the evaluated thetas, each axis spanning theta's box (else the
    values' range)."""
    lines = parallel_lines(study, selected)
    bounds = study.bounds
    if bounds is None:
        values = np.array([line.values for line in lines] or [[0.0] * study.theta_size])
        bounds = tuple(values.min(axis=0)), tuple(values.max(axis=0))
    legend = (f"<div style='font-size:11px;padding:0 0.75em'>{len(lines)} evaluated thetas, "
              "coloured by j_c / j_c': green better than the original, red worse, dark grey "
              "failed; thick: the selected rollout</div>")  # fmt: skip
    title = f"theta ({study.theta_size} coordinates)"
    chart = parallel_coordinates(study.theta_names, bounds[0], bounds[1], lines, title=title)
    return chart + legend


class StudyPanel:
    def __init__(self, gui: viser.GuiApi, on_rollout: Callable[[int], None]):
        self.folder = gui.add_folder("Study", visible=False)
        with self.folder:
            self.title = gui.add_markdown("")
            self.info = gui.add_markdown("")
            self.plot = CostPlot(gui)
            self.parallel = gui.add_html("", visible=False)
            self.rollout = Choice(gui, "Rollout", on_rollout)
            self.components = gui.add_html("")
            self.thetas = gui.add_html("")

    def show(self, study: StudyView, selected: int | None) -> None:
        self.title.content = f"### {study.name}"
        self.info.content = study_summary(study)
        self.plot.update(cost_series(study.rollouts))
        items = [(r.index, rollout_label(r, study.best_index)) for r in study.rollouts]
        self.rollout.set_items(items, selected)
        self.select(study, selected)
        self.folder.visible = True

    def select(self, study: StudyView, selected: int | None) -> None:
        self.components.content = "" if selected is None else components_chart(study, selected)
        flat = not study.theta_is_point  # a point: the scene draws it
        self.parallel.content = theta_chart(study, selected) if flat else ""
        self.parallel.visible = flat
        self.thetas.content = theta_table(study, selected)
