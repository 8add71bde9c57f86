"""The reaching sweep report: targets by case (seed Fig. 3a), case statistics (Fig. 4),
snapshots of one target's original and optimized reach (Fig. 5), and the seed beside ours."""

from __future__ import annotations

import statistics
from pathlib import Path

from services.report import seed
from services.report.data import SweepData, energy_shares, load_sweep, study_rollout_pair
from services.report.markdown import duration, generated_line, mean_std, num, table
from services.report.plots import (
    CASE_LABEL,
    CASES,
    COMPONENTS,
    SOLVER_LABEL,
    case_statistics_figure,
    targets_figure,
)
from services.report.snapshots import strip

IMPROVEMENT = (0.30, 0.50)
"""The issue's goal: the possibly reachable case improves by 30-50 %."""


def _points(data: SweepData) -> dict[str, list]:
    return {s: [((r["target_x"], r["target_y"], r["target_z"]), r["case"])
                for r in data.rows if r["solver"] == s] for s in data.solvers}  # fmt: skip


def run_section(data: SweepData) -> str:
    progress, timing = data.summary["progress"], data.timing
    per_minute = timing.rollouts / (timing.wall_s / 60) if timing.wall_s else None
    mean_rollout = timing.rollout_wall_s / timing.rollouts if timing.rollouts else None
    rows = [
        ["studies", f"{progress['studies']} ({progress['done']} done, {progress['failed']} "
                    f"failed, {progress['cancelled']} cancelled, {progress['finished']} finished)"],
        ["targets", ", ".join(f"{k} {v}" for k, v in data.targets.items())],
        ["solvers", ", ".join(SOLVER_LABEL.get(s, s) for s in data.solvers)],
        ["evaluations (rollouts)", f"{timing.rollouts}"],
        ["wall time (submitted to last result)", duration(timing.wall_s)],
        ["rollouts per minute (all workers)", num(per_minute, 1)],
        ["mean rollout wall time", f"{num(mean_rollout)} s"],
    ]  # fmt: skip
    return table(["", ""], rows)


def partial_note(data: SweepData) -> str | None:
    """A warning when the sweep has not finished: the statistics cover finished studies."""
    progress = data.summary["progress"]
    if progress["finished"] == progress["studies"]:
        return None
    counts = []
    for solver in data.solvers:
        mine = [r for r in data.rows if r["solver"] == solver]
        done = sum(r["case"] is not None for r in mine)
        counts.append(f"{SOLVER_LABEL.get(solver, solver)} {done}/{len(mine)}")
    per_solver = ", ".join(counts)
    return (f"**Partial: {progress['finished']} of {progress['studies']} studies had finished "
            f"when this report was made** (classified per solver: {per_solver}). Every "
            "statistic below covers the finished studies only, and the solvers did not finish "
            "at the same pace, so they cover different targets.")


def share_section(data: SweepData) -> str:
    header = ["solver", *(CASE_LABEL[c] for c in CASES), "not classified"]
    rows = []
    for solver in data.solvers:
        mine = [r for r in data.rows if r["solver"] == solver]
        n = len(mine) or 1
        counts = [sum(r["case"] == c for r in mine) for c in (*CASES, None)]
        rows.append([SOLVER_LABEL.get(solver, solver),
                     *(f"{k} ({100 * k / n:.0f} %)" for k in counts)])  # fmt: skip
    return table(header, rows)


def statistics_section(data: SweepData) -> str:
    stats = data.summary["solvers"]
    header = ["case", "solver", "n", *(f"{c} (seed)" for c in COMPONENTS), "evaluations (seed)"]
    rows = []
    for case in CASES:
        for solver in data.solvers:
            cell = stats[solver][case]
            rows.append([
                CASE_LABEL[case], SOLVER_LABEL.get(solver, solver), cell["count"],
                *(f"{mean_std(cell[c])} ({num(seed.reaching_value(case, c, solver))})"
                  for c in (*COMPONENTS, "evaluations")),
            ])  # fmt: skip
    return table(header, rows)


def checks(data: SweepData) -> list[tuple[str, bool | None, str]]:
    """The issue's qualitative goals: (statement, held or None if no data, our numbers)."""
    stats = data.summary["solvers"]
    totals = [r["rel_total"] for r in data.rows if r["rel_total"] is not None]
    out = [("best relative cost <= 1 everywhere", bool(totals) and max(totals) <= 1.0 + 1e-9,
            f"max over {len(totals)} studies: {num(max(totals) if totals else None, 3)}")]
    for solver in data.solvers:
        mean = stats[solver]["possibly_reachable"]["total"]["mean"]
        gain = None if mean is None else 1.0 - mean
        held = None if gain is None else IMPROVEMENT[0] <= gain <= IMPROVEMENT[1]
        out.append((f"{SOLVER_LABEL.get(solver, solver)}: possibly reachable improves 30-50 %",
                    held, f"improvement {num(None if gain is None else 100 * gain, 0)} %"))
    if {"bo", "cmaes"} <= set(data.solvers):
        for case in CASES:
            bo, cma = (stats[s][case]["evaluations"]["mean"] for s in ("bo", "cmaes"))
            held = None if bo is None or cma is None else bo < cma
            out.append((f"{CASE_LABEL[case]}: BO converges in fewer evaluations than CMA-ES",
                        held, f"BO {num(bo, 1)}, CMA-ES {num(cma, 1)}"))
    return out


def checks_section(items) -> str:
    mark = {True: "yes", False: "**no**", None: "no data"}
    return table(["goal (issue 7)", "held", "ours"], [[s, mark[h], n] for s, h, n in items])


def snapshot_study(data: SweepData) -> dict | None:
    """The target to draw: the possibly reachable study whose best improved most, else the
    study whose best improved most."""
    rows = [r for r in data.rows if r["rel_total"] is not None and r["best_index"]]
    preferred = [r for r in rows if r["case"] == "possibly_reachable"] or rows
    return min(preferred, key=lambda r: r["rel_total"], default=None)


def cost_facts(data: SweepData, shares: list[float]) -> list[str]:
    """What the stored costs say about the optimum: the energy term's weight in j_c and
    where the best CoM goals sit in their box."""
    facts = []
    if shares:
        facts.append(
            f"The energy term is most of j_c here: a median {100 * statistics.median(shares):.0f} "
            f"% of the original rollout's j_c over {len(shares)} studies (range "
            f"{100 * min(shares):.0f}-{100 * max(shares):.0f} %), so the optimizer mostly "
            "lowers the torques, and the reachable targets, whose original already attains "
            "them, still improve a lot.")  # fmt: skip
    _, upper = data.box
    best = [r["best_theta"] for r in data.rows if r["best_theta"] and r["best_index"]]
    if upper is not None and best:
        top = sum(t[2] >= upper[2] - 0.005 for t in best)
        facts.append(
            f"{top} of {len(best)} improved CoM goals lie within 5 mm of the box's top "
            f"(z = {upper[2]:.2f} m, the straightest legs the bounds allow).")
    return facts


def comparison(data: SweepData, items, shares: list[float]) -> str:
    held = [s for s, h, _ in items if h]
    missed = [f"{s} ({n})" for s, h, n in items if h is False]
    text = [f"Where we agree with the seed: {'; '.join(held) or 'nowhere yet'}."]
    if missed:
        text.append(f"Where we differ: {'; '.join(missed)}.")
    text += cost_facts(data, shares)
    text.append(
        "Why numbers may differ: the seed ran OCRA's controller in Gazebo/ODE; we run a "
        "re-implemented weighted QP (ProxSuite) on MuJoCo with our own contact model, box "
        "soles and torque limits as constraints, so the same CoM goal does not give the same "
        "rollout. The cases themselves depend on that: a target the seed's robot could just "
        "reach may be a near miss here and the reverse, which moves targets between cases and "
        "changes every per-case mean. The seed's values were read off its bar charts and "
        "its target count per case is not given, so agreement is judged qualitatively."
    )
    return "\n\n".join(text)


def write_reaching_report(url: str, sweep_id: int, out: Path, command: str,
                          snapshots: bool = True) -> Path:
    """Write `out`/README.md and its figures for sweep `sweep_id`; returns the markdown path."""
    out.mkdir(parents=True, exist_ok=True)
    data = load_sweep(url, sweep_id)
    stats = data.summary["solvers"]
    targets_figure(out / "reaching_targets.png", data.solvers, _points(data), data.box)
    case_statistics_figure(out / "reaching_case_statistics.png", data.solvers, stats,
                           seed.reaching_value)  # fmt: skip
    items = checks(data)
    parts = [
        f"# Reaching sweep {data.id}: {data.name}", generated_line(command),
        *filter(None, [partial_note(data)]),
        "## Run", run_section(data),
        "## Targets by case (seed Fig. 3a)",
        "A target is *reachable* when the original rollout attains it (hand within 3 cm), "
        "*possibly reachable* when only the optimized one does, *unreachable* otherwise. "
        "The dashed box is the CoM goal's range (the feet's support area, z in the bounds).",
        "![targets](reaching_targets.png)", share_section(data),
        "## Best relative costs and evaluations per case (seed Fig. 4)",
        "Mean ± standard deviation over the targets of each case of the best rollout's costs "
        "relative to the original rollout's (eq. 13, per component), and of the evaluations "
        "each study ran (the original included); the seed's means in parentheses and as black "
        "diamonds.",
        "![case statistics](reaching_case_statistics.png)", statistics_section(data),
        "## Goals", checks_section(items),
    ]  # fmt: skip
    pick = snapshot_study(data) if snapshots else None
    if pick is not None:
        study, original, best = study_rollout_pair(url, pick["study_id"])
        target = ", ".join(f"{v:.2f}" for v in study.params["target"])
        strip(url, study, [("original", original), (f"optimized (#{best.index})", best)],
              out / "reaching_snapshots.png",
              f"study {study.id} ({SOLVER_LABEL.get(study.solver, study.solver)}), target "
              f"({target}), {CASE_LABEL[study.case]}")  # fmt: skip
        parts += [
            "## Original and optimized reach (seed Fig. 5)",
            f"Study {study.id}, target ({target}) m (green sphere): the original CoM goal "
            f"{_theta(original.theta)} {'attains' if original.attained else 'misses'} it; "
            f"the optimized {_theta(best.theta)} (evaluation {best.index}) "
            f"{'attains' if best.attained else 'misses'} it, relative j_c "
            f"{num(best.rel_total, 3)}.",
            "![snapshots](reaching_snapshots.png)",
        ]  # fmt: skip
    shares = energy_shares(url, sweep_id)
    parts += ["## Comparison with the seed", comparison(data, items, shares)]
    path = out / "README.md"
    path.write_text("\n\n".join(parts) + "\n")
    return path


def _theta(theta) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in theta) + ") m"
