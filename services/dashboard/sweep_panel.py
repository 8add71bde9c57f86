"""The sweep part of the control panel: progress, per-case bars per solver (the seed's
Fig. 4), the solver whose cases colour the targets, and a picker of the sweep's studies."""

from __future__ import annotations

from collections.abc import Callable

import viser

from core.costs import CostConvention
from services.dashboard.charts import Bar, bar_chart
from services.dashboard.colors import solver_color
from services.dashboard.views import Entry, SweepView
from services.dashboard.widgets import Choice

CASE_LABELS = {"reachable": "reachable", "possibly_reachable": "possibly reachable",
               "unreachable": "unreachable"}  # fmt: skip


def case_bars(sweep: SweepView, metric: str) -> list[tuple[str, list[Bar]]]:
    """Per case, one bar per solver: the mean (and std) of `metric` over its finished studies."""
    groups = []
    for case, label in CASE_LABELS.items():
        bars = []
        for solver in sweep.solvers:
            stats = sweep.summary["solvers"][solver][case]
            values = stats[metric]
            bars.append(Bar(f"{solver} (n={stats['count']})", values["mean"],
                            solver_color(solver), values["std"]))  # fmt: skip
        groups.append((label, bars))
    return groups


def sweep_summary(sweep: SweepView) -> str:
    p = sweep.summary["progress"]
    return (f"**{sweep.scenario}** · solvers {', '.join(sweep.solvers)} · "
            f"**{sweep.summary['state']}**  \n{p['finished']}/{p['studies']} studies finished "
            f"({p['failed']} failed, {p['running']} running, {p['queued']} queued) · "
            f"{p['evaluations']} evaluations  \n"
            f"{CostConvention(sweep.cost_convention, sweep.cost_weights).describe()}  \n"
            f"owner **{sweep.owner}** · priority {sweep.priority}")  # fmt: skip


class SweepPanel:
    def __init__(self, gui: viser.GuiApi, on_study: Callable[[int], None],
                 on_solver: Callable[[str], None]):  # fmt: skip
        self.folder = gui.add_folder("Sweep", visible=False)
        with self.folder:
            self.title = gui.add_markdown("")
            self.info = gui.add_markdown("")
            self.solver = Choice(gui, "Targets by", on_solver,
                                 hint="whose cases colour the targets")  # fmt: skip
            self.costs = gui.add_html("")
            self.evaluations = gui.add_html("")
            self.study = Choice(gui, "Open study", on_study)

    @property
    def solver_key(self) -> str | None:
        return self.solver.key

    def show(self, sweep: SweepView, studies: list[Entry]) -> None:
        self.title.content = f"### {sweep.name}"
        self.info.content = sweep_summary(sweep)
        self.solver.set_items([(s, s) for s in sweep.solvers], self.solver.key)
        self.costs.content = bar_chart(case_bars(sweep, "total"),
                                       title="Best relative cost per case (mean ± std)",
                                       reference=1.0, reference_label="original = 1")  # fmt: skip
        self.evaluations.content = bar_chart(case_bars(sweep, "evaluations"),
                                             title="Evaluations per case (mean ± std)")
        self.study.set_items([(None, "choose one of its studies…")]
                             + [(e.id, e.label) for e in studies], None)  # fmt: skip
        self.folder.visible = True
