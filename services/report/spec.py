"""The report of spec studies (scenario "spec"): one task-set document, several studies of it
(e.g. one per solver). Per study its run, the original against the best rollout and the best
theta by parameter name; figures of the relative cost per evaluation, the evaluated thetas in
parallel coordinates, and the CoM and finish task traces of the original and the bests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from core.costs import CostBreakdown, CostConvention, relative_costs
from core.scenarios.spec import ScenarioSpec
from services.report.data import StudyData, export_studies, load_replay, load_studies
from services.report.markdown import duration, generated_line, num, table
from services.report.plots import (
    SOLVER_LABEL,
    parallel_coordinates_figure,
    spec_costs_figure,
    spec_traces_figure,
    study_color,
)
from services.report.snapshots import strip
from services.store.models import Rollout, Study
from services.store.sweeps import bo_preset

COSTS = "spec_costs.png"
THETA = "spec_theta.png"
TRACES = "spec_traces.png"
SNAPSHOTS = "spec_snapshots.png"
RELATIVE = ("total", "tracking", "goal", "energy")


def load_spec(studies: list[StudyData]) -> ScenarioSpec:
    """The one spec the studies ran (a LookupError if one is not a spec study, or if they ran
    different specs)."""
    first = None
    for data in studies:
        study = data.study
        if study.scenario != "spec":
            raise LookupError(f"study {study.id} is a {study.scenario} study, not a spec study")
        if first is None:
            first = study
        elif _key(study) != _key(first):
            raise LookupError(f"studies {first.id} and {study.id} ran different specs "
                              f"({_name(first)!r}, {_name(study)!r}): one spec per report")
    try:
        return ScenarioSpec.model_validate(first.params["spec"])
    except (KeyError, ValidationError) as exc:
        raise LookupError(f"study {first.id}'s stored spec does not validate: "
                          f"{str(exc).splitlines()[0]}") from None


def _key(study: Study) -> str:
    return json.dumps(study.params.get("spec"), sort_keys=True)


def _name(study: Study) -> str:
    return (study.params.get("spec") or {}).get("name", "?")


def theta_names(spec: ScenarioSpec) -> list[str]:
    """One name per theta coordinate, in declaration order: `p[0]`, `p[1]`, ... (`p` alone
    for a one-number parameter)."""
    names = []
    for name, p in spec.free_parameters():
        names += [name] if p.size == 1 else [f"{name}[{k}]" for k in range(p.size)]
    return names


def convention(study: Study) -> CostConvention:
    return CostConvention(study.cost_convention, study.cost_weights)


def relative(rollout: Rollout | None, original: Rollout | None,
             study: Study) -> dict[str, float] | None:
    """j_c and each term as it enters j_c over the original's, under the study's convention
    (recomputed from the stored terms, as the worker does)."""
    def cost(r: Rollout) -> CostBreakdown:
        return CostBreakdown(r.tracking, r.goal, r.energy, r.t_end, convention(study))

    if rollout is None or original is None or rollout.j_c is None or original.j_c is None:
        return None
    return relative_costs(cost(rollout), cost(original))


def solver_label(study: Study) -> str:
    """`CMA-ES`, `BO skopt`: the solver and, for BO, its preset."""
    preset = bo_preset(study.solver, study.solver_options or {})
    solver = SOLVER_LABEL.get(study.solver, study.solver)
    return f"{solver} {preset}" if preset else solver


def label(study: Study) -> str:
    """`CMA-ES (study 3)`, `BO skopt (study 4)`."""
    return f"{solver_label(study)} (study {study.id})"


def _done(data: StudyData) -> list[Rollout]:
    return [r for r in data.study.rollouts if r.state in ("done", "failed")]


def _cm(value) -> str:
    return "-" if value is None else f"{100 * value:.2f}"


def _yes(value) -> str:
    return "-" if value is None else ("yes" if value else "no")


def _point(value) -> str:
    if isinstance(value, str):
        return f"`{value}`"
    return "(" + ", ".join(v if isinstance(v, str) else f"{v:g}" for v in value) + ")"


# --- markdown --------------------------------------------------------------------------------


def spec_section(spec: ScenarioSpec, studies: list[StudyData]) -> list[str]:
    names = iter(theta_names(spec))
    rows = []
    for _, p in spec.free_parameters():
        for k in range(p.size):
            rows.append([f"`{next(names)}`", f"{p.original[k]:g}", f"{p.lower[k]:g}",
                         f"{p.upper[k]:g}"])  # fmt: skip
    fixed = [f"`{name}` = {_point(p.value)}" for name, p in spec.parameters.items()
             if not p.free]  # fmt: skip
    tasks = [f"`{t.name}` ({t.kind}{f', {t.frame}' if t.frame else ''}"
             f"{', cost' if t.name in spec.cost.tasks else ''})" for t in spec.tasks]
    finish = spec.finish
    rule = ("none: every rollout runs to its time limit" if finish is None else
            f"`{finish.task}` within {100 * finish.radius:g} cm of {_point(finish.point)}")
    text = [f"Spec **{spec.name}**: robot {spec.robot.model}, {spec.robot.setup}; "
            f"{spec.control.controller} controller at {spec.control.rate} Hz; time limit "
            f"{spec.time_limit_factor:g} x the longest trajectory.",
            f"Tasks: {', '.join(tasks)}.  \nCost tasks: "
            f"{', '.join(f'`{t}`' for t in spec.cost.tasks)}; the spec's "
            f"{CostConvention(spec.cost.convention, spec.cost.weights).describe()}.  \n"
            f"Finish: {rule}.  \nFixed parameters: {', '.join(fixed) or 'none'}.",
            f"theta: {len(rows)} free coordinates, in declaration order, each in its box:",
            table(["coordinate", "original", "lower", "upper"], rows)]  # fmt: skip
    spec_box = ([v for _, p in spec.free_parameters() for v in p.lower],
                [v for _, p in spec.free_parameters() for v in p.upper])
    own = [d.study.id for d in studies if d.study.lower is not None
           and (list(d.study.lower), list(d.study.upper)) != spec_box]
    if own:
        text.append(f"Studies {', '.join(map(str, own))} ran their own box (below, and in "
                    "the parallel coordinates).")
    return text


def run_rows(studies: list[StudyData]) -> list[list]:
    rows = []
    for data in studies:
        s = data.study
        best = relative(data.best, data.original, s)
        rows.append([s.id, SOLVER_LABEL.get(s.solver, s.solver),
                     bo_preset(s.solver, s.solver_options or {}) or "-",
                     s.params.get("controller") or "(spec's)",
                     convention(s).describe().replace(" cost convention", ""), s.state,
                     s.reason or "-", f"{data.evaluations} / {s.budget or '-'}",
                     "-" if s.best_index is None else s.best_index,
                     num(None if best is None else best["total"], 3),
                     duration(data.timing.wall_s),
                     f"{data.timing.rollout_wall_s:.0f} s"])  # fmt: skip
    return rows


def outcome_rows(data: StudyData, tasks: list[str]) -> list[list]:
    """Original against best: relative costs, the finish rule's outcome, fall, t_end and
    each positioned task's final error."""
    original, best, study = data.original, data.best, data.study
    motions = (original, best)
    rels = [relative(r, original, study) for r in motions]
    summaries = [(r.summary or {}) if r is not None else {} for r in motions]
    rows = [["evaluation", *("-" if r is None else r.index for r in motions)],
            ["j_c", *(num(None if r is None else r.j_c, 3) for r in motions)]]
    for key in RELATIVE:
        name = "relative j_c" if key == "total" else f"relative {key}"
        rows.append([name, *(num(None if rel is None else rel[key], 3) for rel in rels)])
    rows += [["attained (finish rule)", *(_yes(None if r is None else r.attained)
                                           for r in motions)],
             ["finish error, final (cm)", *(_cm(s.get("finish_error_final"))
                                            for s in summaries)],
             ["fell", *(_fall(r) for r in motions)],
             ["t_end (s)", *(num(None if r is None else r.t_end) for r in motions)]]
    for task in tasks:
        rows.append([f"`{task}` error, final (cm)",
                     *(_cm((s.get("task_errors_final") or {}).get(task)) for s in summaries)])
    return rows  # fmt: skip


def _fall(rollout: Rollout | None) -> str:
    if rollout is None or rollout.fell is None:
        return "-"
    if not rollout.fell:
        return "no"
    at = (rollout.summary or {}).get("fall_time")
    return "yes" if at is None else f"yes, at {at:.2f} s"


def theta_rows(data: StudyData, names: list[str]) -> list[list]:
    """Each coordinate's box (the study's, fixed when it started) and original and best."""
    s, original, best = data.study, data.original, data.best
    columns = [s.lower, s.upper, None if original is None else original.theta,
               None if best is None else best.theta]
    return [[f"`{name}`", *("-" if c is None else f"{c[k]:.4f}" for c in columns)]
            for k, name in enumerate(names)]  # fmt: skip


def _tasks(studies: list[StudyData]) -> list[str]:
    """The tasks with a final error in any original or best summary, in first-seen order."""
    out: list[str] = []
    for data in studies:
        for r in (data.original, data.best):
            for task in ((r.summary or {}).get("task_errors_final") or {}) if r else ():
                if task not in out:
                    out.append(task)
    return out


# --- figures ---------------------------------------------------------------------------------


def costs_input(studies: list[StudyData]) -> list[dict]:
    return [{"label": label(d.study), "index": [r.index for r in _done(d)],
             "relative": [r.rel_total for r in _done(d)]} for d in studies]  # fmt: skip


def theta_input(studies: list[StudyData], spec: ScenarioSpec) -> list[dict]:
    spec_lower = [v for _, p in spec.free_parameters() for v in p.lower]
    spec_upper = [v for _, p in spec.free_parameters() for v in p.upper]
    out = []
    for data in studies:
        rollouts = _done(data)
        position = {r.index: k for k, r in enumerate(rollouts)}
        out.append({"label": label(data.study),
                    "lower": data.study.lower or spec_lower,
                    "upper": data.study.upper or spec_upper,
                    "thetas": [r.theta for r in rollouts],
                    "relative": [r.rel_total for r in rollouts],
                    "original": position.get(0),
                    "best": position.get(data.study.best_index)})  # fmt: skip
    return out


def _positions(study: Study, task: str, q: np.ndarray, cache: dict) -> np.ndarray:
    """A task's positions along replayed configurations (a task that was not recorded)."""
    from core.scenarios import make_scenario

    key = json.dumps(study.params, sort_keys=True)
    if key not in cache:
        cache[key] = make_scenario("spec", **study.params).setup
    setup = cache[key]
    kin, nv = setup.controller.kin, setup.robot.nv
    out = []
    for row in np.asarray(q, dtype=float):
        kin.update(row, np.zeros(nv))
        out.append(np.array(setup.tasks[task].position(kin), dtype=float))
    return np.array(out).reshape(-1, 3)


def traces_input(url: str, studies: list[StudyData], spec: ScenarioSpec) -> list[dict]:
    """The CoM task's column and the finish task's (without a finish: the first other cost
    task's) of the original and each study's best rollout."""
    com = next(t.name for t in spec.tasks if t.kind == "com")
    finish = spec.finish
    other = finish.task if finish is not None else next(
        (t for t in spec.cost.tasks if t != com), None)
    tasks = [com] + ([other] if other not in (None, com) else [])
    chosen: list[tuple[str, str, Study, Rollout, bool]] = []
    def same_run(study: Study, rollout: Rollout) -> tuple:
        return json.dumps(study.params, sort_keys=True), tuple(rollout.theta)

    originals = set()
    for data in studies:  # one original per distinct run (one unless a study set its own)
        if data.original is not None and same_run(data.study, data.original) not in originals:
            originals.add(same_run(data.study, data.original))
            chosen.append(("original", "0.35", data.study, data.original, True))
    if len(chosen) > 1:
        chosen = [(f"original (study {s.id})", c, s, r, t) for _, c, s, r, t in chosen]
    kept = []  # bests that are their study's original: named on the original's line
    for k, data in enumerate(studies):
        best = data.best
        if best is None:
            continue
        if data.original is not None and best.id == data.original.id:
            kept.append((same_run(data.study, best), label(data.study)))
            continue
        chosen.append((f"{label(data.study)} best, #{best.index}", study_color(k), data.study,
                       best, False))  # fmt: skip
    for i, (name, color, study, rollout, is_original) in enumerate(chosen):
        same = [who for run, who in kept if run == same_run(study, rollout)]
        if is_original and same:
            chosen[i] = (f"{name} = best of {', '.join(same)}", color, study, rollout, True)
    replays = {r.id: load_replay(url, r.id) for _, _, _, r, _ in chosen}
    cache: dict = {}
    columns = []
    for task in tasks:
        motions = []
        for name, color, study, rollout, is_original in chosen:
            replay = replays[rollout.id]
            x = replay.get(task)
            if x is None:
                x = _positions(study, task, replay["q"], cache)
            motions.append({"label": name, "color": color, "t": replay["t"], "x": x,
                            "ref": replay.get(f"{task}_ref"), "thick": is_original,
                            "fall_time": (rollout.summary or {}).get("fall_time")})  # fmt: skip
        points = []
        if finish is not None and task == finish.task:
            seen = set()
            for _, _, _, rollout, _ in chosen:
                point = (rollout.summary or {}).get("finish_point")
                if point is not None and tuple(point) not in seen:
                    seen.add(tuple(point))
                    points.append((point, finish.radius))
        kind = "CoM" if task == com else "finish task" if finish and task == finish.task else \
            "cost task"
        columns.append({"title": f"{kind} `{task}`".replace("`", ""), "motions": motions,
                        "points": points})  # fmt: skip
    return columns


def snapshot_motions(studies: list[StudyData]) -> list[tuple[str, Rollout]]:
    """(label, rollout): the first study's original, then each study's best unless it is
    that study's original (every study of one spec is drawn in the first one's scene)."""
    out = []
    if studies[0].original is not None:
        out.append(("original", studies[0].original))
    for data in studies:
        best = data.best
        if best is not None and (data.original is None or best.id != data.original.id):
            out.append((f"{solver_label(data.study)}, study {data.study.id}, "
                        f"#{best.index}", best))
    return out


# --- the report ------------------------------------------------------------------------------


def write_spec_report(url: str, study_ids: list[int], out: Path, command: str,
                      snapshots: bool = True) -> Path:
    """Write `out`/README.md and its figures for spec studies of one spec; returns its path."""
    studies = load_studies(url, study_ids)
    spec = load_spec(studies)
    out.mkdir(parents=True, exist_ok=True)
    names = theta_names(spec)
    tasks = _tasks(studies)
    spec_costs_figure(out / COSTS, costs_input(studies))
    parallel_coordinates_figure(out / THETA, names, theta_input(studies, spec))
    figures = ["## Relative cost per evaluation",
               "Each evaluation's j_c over its study's original (index 0) rollout's, under the "
               "study's convention (log scale); the line is the best so far, crosses on top "
               "are evaluations without a cost.",
               f"![relative cost per evaluation]({COSTS})",
               "## Evaluated thetas (parallel coordinates)",
               "One vertical axis per theta coordinate, scaled to the study's box (its lower "
               "and upper bounds under and over each axis); each evaluation a line coloured by "
               "its relative cost, the original black and the best red.",
               f"![parallel coordinates of theta]({THETA})"]  # fmt: skip
    if any(d.original is not None for d in studies):
        spec_traces_figure(out / TRACES, traces_input(url, studies, spec),
                           f"{spec.name}: original and best rollouts")
        figures += ["## CoM and finish task against time",
                    "x, y and z of the original (grey) and of each study's best rollout; "
                    "dashed: the task's reference, dotted after a fall (crossed); green: the "
                    "finish point and its radius, a dot at each rollout's last sample.",
                    f"![CoM and finish task traces]({TRACES})"]  # fmt: skip
    parts = [f"# Spec studies {', '.join(str(i) for i in study_ids)}: {spec.name}",
             generated_line(command), "## Spec", *spec_section(spec, studies), "## Runs",
             "Relative costs are over each study's original rollout (index 0), under the "
             "study's convention. Below, per study, its original against its best: a task's "
             "final error is its distance at t_end from where it was to end (its trajectory's "
             "goal, or its start if it holds); a rollout that meets the finish rule stops "
             "there.",
             table(["study", "solver", "BO preset", "controller", "costs", "state", "reason",
                    "evaluations / budget", "best", "best relative j_c", "wall time",
                    "rollout time (sum)"], run_rows(studies))]  # fmt: skip
    for data in studies:
        parts += [f"## Study {data.study.id}: {solver_label(data.study)}",
                  f"Study name: {data.study.name}; seed {data.study.seed}."]
        if data.original is None:
            parts.append(f"No evaluation stored yet (the study is {data.study.state}).")
            continue
        parts += [table(["", "original", "best"], outcome_rows(data, tasks)), "Best theta:",
                  table(["coordinate", "lower", "upper", "original", "best"],
                        theta_rows(data, names))]  # fmt: skip
    parts += figures
    if snapshots:
        motions = snapshot_motions(studies)
        if motions:
            strip(url, studies[0].study, motions, out / SNAPSHOTS, spec.name)
            parts += ["## Snapshots",
                      "The original and each study's best rollout (when not the original), "
                      "the finish point as a green sphere.",
                      f"![snapshots]({SNAPSHOTS})"]  # fmt: skip
    export = export_studies(url, study_ids)
    (out / "studies.json").write_text(json.dumps(export, indent=1, default=str) + "\n")
    parts.append("The studies' and rollouts' rows (no replay data) are in "
                 "[studies.json](studies.json).")
    path = out / "README.md"
    path.write_text("\n\n".join(parts) + "\n")
    return path
