"""The sit-to-stand report: CoM against time (seed Fig. 6 and 9), costs in percent of the
original (Fig. 8), time to reach z = 0.5 m, snapshots (Fig. 10), the seed beside ours."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from core.costs import CostBreakdown, CostConvention, relative_costs
from services.report import seed
from services.report.data import StudyData, export_studies, load_replay, load_studies
from services.report.markdown import duration, generated_line, num, table
from services.report.plots import (
    COMPONENTS,
    SOLVER_LABEL,
    standing_com_figure,
    standing_costs_figure,
)
from services.report.snapshots import strip
from services.store.models import Rollout

HEIGHT = 0.5
CASES = ("original", "optimized", "original_support", "optimized_support")
LABEL = {"original": "original", "optimized": "optimized",
         "original_support": "original w/ support", "optimized_support": "optimized w/ support"}


def _cost(rollout: Rollout | None, convention: CostConvention) -> CostBreakdown | None:
    if rollout is None or rollout.j_c is None:
        return None
    return CostBreakdown(rollout.tracking, rollout.goal, rollout.energy, rollout.t_end,
                         convention)


def convention_of(pair: dict[str, StudyData]) -> CostConvention:
    """The one cost convention of a solver's studies (the percentages need one)."""
    found = {(d.study.cost_convention, json.dumps(d.study.cost_weights, sort_keys=True))
             for d in pair.values()}
    if len(found) > 1:
        raise LookupError(f"the studies {[d.study.id for d in pair.values()]} score their "
                          f"rollouts differently: {sorted(found)}")
    study = pair["plain"].study
    return CostConvention(study.cost_convention, study.cost_weights)


def group(studies: list[StudyData]) -> dict[str, dict[str, StudyData]]:
    """solver -> {"plain": study without support, "support": study with it}."""
    out: dict[str, dict[str, StudyData]] = {}
    for data in studies:
        if data.study.scenario != "standing":
            raise LookupError(f"study {data.study.id} is a {data.study.scenario} study")
        key = "support" if data.study.params.get("support") else "plain"
        if key in out.setdefault(data.study.solver, {}):
            raise LookupError(f"two {data.study.solver} studies {key.replace('plain', 'without')}"
                              f" support: {out[data.study.solver][key].study.id}, "
                              f"{data.study.id}")  # fmt: skip
        out[data.study.solver][key] = data
    for solver, pair in out.items():
        if "plain" not in pair:
            raise LookupError(f"{solver}: a study without support is needed as the reference")
        convention_of(pair)
    return out


def percent(pair: dict[str, StudyData]) -> dict[str, dict[str, float]]:
    """The solver's four motions' costs in percent of its original (one convention)."""
    return percent_of_original(motions(pair), convention_of(pair))


def motions(pair: dict[str, StudyData]) -> dict[str, Rollout]:
    """The four rollouts of a solver: original and optimized, without and with support."""
    out = {"original": pair["plain"].original, "optimized": pair["plain"].best}
    if "support" in pair:
        out |= {"original_support": pair["support"].original,
                "optimized_support": pair["support"].best}  # fmt: skip
    return {k: v for k, v in out.items() if v is not None}


def percent_of_original(rollouts: dict[str, Rollout],
                        convention: CostConvention) -> dict[str, dict[str, float]]:
    reference = _cost(rollouts.get("original"), convention)
    out = {}
    for case, rollout in rollouts.items():
        cost = _cost(rollout, convention)
        if reference is not None and cost is not None:
            out[case] = {k: 100.0 * v for k, v in relative_costs(cost, reference).items()}
    return out


def marks(data: StudyData) -> dict:
    """Toe, heel and bench x lines for the x plot (from the scenario's seat and feet)."""
    from core.scenarios import make_scenario
    from core.sim.scene import SOLE_CORNERS

    scenario = make_scenario("standing", **data.study.params)
    robot = scenario.setup.robot
    kin = robot.model.createData()
    pin.framesForwardKinematics(robot.model, kin, scenario.setup.q0)
    soles = [kin.oMf[robot.model.getFrameId(f"{s}_sole")].translation[0] for s in "lr"]
    return {"height": HEIGHT, "x": {"toe": max(soles) + SOLE_CORNERS[:, 0].max(),
                                    "heel": min(soles) + SOLE_CORNERS[:, 0].min(),
                                    "bench": scenario.bench_x}}  # fmt: skip


def _motion(url: str, label: str, rollout: Rollout) -> dict:
    replay = load_replay(url, rollout.id)
    return {"label": label, "t": replay["t"], "com": replay["com"],
            "fall_time": (rollout.summary or {}).get("fall_time")}  # fmt: skip


def com_figures(url: str, grouped, out: Path, mark: dict) -> list[str]:
    names = []
    for solver, pair in grouped.items():
        rollouts = motions(pair)
        panels = []
        for suffix, title in (("", "without support"), ("_support", "with support")):
            chosen = [(LABEL[c], rollouts[c]) for c in (f"original{suffix}", f"optimized{suffix}")
                      if c in rollouts]
            if chosen:
                release = (chosen[0][1].summary or {}).get("release_time", 2.0)
                panels.append({"title": title, "release": release,
                               "motions": [_motion(url, *m) for m in chosen]})  # fmt: skip
        name = f"standing_com_{solver}.png"
        standing_com_figure(out / name, panels, mark,
                            f"CoM of the sit-to-stand, {SOLVER_LABEL.get(solver, solver)}")
        names.append(name)
    return names


def outcome_rows(grouped) -> list[list]:
    rows = []
    for solver, pair in grouped.items():
        rollouts = motions(pair)
        percents = percent(pair)
        for case in CASES:
            r = rollouts.get(case)
            if r is None:
                continue
            s = r.summary or {}
            rows.append([SOLVER_LABEL.get(solver, solver), LABEL[case], r.index,
                         _theta(r.theta), "yes" if r.stood else "no",
                         num(s.get("fall_time")), num(s.get("time_to_height")),
                         num(r.j_c, 1), num(percents.get(case, {}).get("total"), 1)])  # fmt: skip
    return rows


def height_rows(grouped) -> list[list]:
    """Time to reach z = 0.5 m without and with support, optimized and original."""
    rows = []
    for solver, pair in grouped.items():
        rollouts = motions(pair)
        for kind in ("original", "optimized"):
            plain, support = rollouts.get(kind), rollouts.get(f"{kind}_support")
            t0 = (plain.summary or {}).get("time_to_height") if plain else None
            t1 = (support.summary or {}).get("time_to_height") if support else None
            ratio = t0 / t1 if t0 and t1 else None
            rows.append([SOLVER_LABEL.get(solver, solver), kind, num(t0), num(t1),
                         num(ratio)])  # fmt: skip
    return rows


def study_rows(studies: list[StudyData]) -> list[list]:
    return [[d.study.id, SOLVER_LABEL.get(d.study.solver, d.study.solver),
             "yes" if d.study.params.get("support") else "no", d.study.state,
             d.study.reason or "-", d.evaluations, d.study.best_index,
             duration(d.timing.wall_s), f"{d.timing.rollout_wall_s:.0f} s"]
            for d in studies]  # fmt: skip


def checks(grouped) -> list[tuple[str, bool | None, str]]:
    out = []
    for solver, pair in grouped.items():
        r = motions(pair)
        name = SOLVER_LABEL.get(solver, solver)
        o, b = r.get("original"), r.get("optimized")
        out.append((f"{name}: the original falls", None if o is None else bool(o.fell),
                    _outcome(o)))
        out.append((f"{name}: the optimized stands", None if b is None else bool(b.stood),
                    _outcome(b)))
        for kind in ("original", "optimized"):
            plain, support = r.get(kind), r.get(f"{kind}_support")
            t0 = (plain.summary or {}).get("time_to_height") if plain else None
            t1 = (support.summary or {}).get("time_to_height") if support else None
            held = None if support is None or t1 is None else (t0 is None or t1 < t0)
            out.append((f"{name}: support shortens the time to z = 0.5 m ({kind})", held,
                        f"{num(t0)} s without, {num(t1)} s with"))
    return out


def _outcome(rollout: Rollout | None) -> str:
    if rollout is None:
        return "no rollout"
    s = rollout.summary or {}
    if rollout.stood:
        return f"stood (CoM within 3 cm of the goal at {num(s.get('t_end'))} s)"
    fell = f"fell at {num(s.get('fall_time'))} s" if rollout.fell else "did not fall"
    return f"{fell}, did not stand"


def _theta(theta) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in theta) + ")"


def fall_facts(url: str, original: Rollout | None) -> list[str]:
    """What the original's replay shows about its fall (CoM lag at the release, sinking)."""
    if original is None or not original.fell:
        return []
    replay = load_replay(url, original.id)
    t, com, ref = replay["t"], replay["com"], replay["com_ref"]
    s = original.summary or {}
    facts = []
    fall = s.get("fall_time")
    if fall is not None:
        i = int(np.abs(t - fall).argmin())
        peak = int(np.argmax(np.where(t >= fall, com[:, 2], -np.inf)))
        facts.append(
            f"Our original is flagged as fallen at {fall:.2f} s because its CoM already trails "
            f"its reference by {np.linalg.norm(com[i] - ref[i]):.2f} m when the thigh contacts "
            f"are released (more than the 0.10 m fall threshold); it physically topples "
            f"backwards a little later, its CoM height peaking at {t[peak]:.1f} s and then "
            f"dropping, close to the seed's 2.7 s.")  # fmt: skip
    if com[:, 2].min() < 0:
        facts.append(
            f"After the fall its CoM goes down to z = {com[:, 2].min():.2f} m, below the floor: "
            "only the soles and the thigh boxes collide in our scene, so a fallen robot sinks "
            "and its tracking and goal errors keep growing until the time limit. This inflates "
            "the original's cost, the denominator of every percentage here.")  # fmt: skip
    return facts


def comparison(url: str, grouped, items) -> str:
    held = [s for s, h, _ in items if h]
    missed = [f"{s} ({n})" for s, h, n in items if h is False]
    text = [f"Where we agree with the seed: {'; '.join(held) or 'nowhere yet'}."]
    if missed:
        text.append(f"Where we differ: {'; '.join(missed)}.")
    totals = {solver: percent(pair) for solver, pair in grouped.items()}
    ours = "; ".join(
        f"{SOLVER_LABEL.get(s, s)}: " + ", ".join(
            f"{LABEL[c]} {num(p.get(c, {}).get('total'), 1)} %" for c in CASES[1:])
        for s, p in totals.items())  # fmt: skip
    seeds = ", ".join(f"{LABEL[c]} {v:g} %" for c, v in seed.STANDING_TOTAL_PERCENT.items())
    text.append(f"j_c in percent of the original: ours {ours}; the seed's {seeds}. The "
                f"seed's original lost balance at about {seed.STANDING_FALL_TIME} s and its "
                f"support made reaching z = 0.5 m over {seed.STANDING_HEIGHT_RATIO}x faster.")
    first = next(iter(grouped.values()))
    text += fall_facts(url, first["plain"].original)
    support = first.get("support")
    if support is not None and support.original is not None and support.original.fell:
        text.append(
            "The original motion falls with the support too, where the seed's cost only 13 % "
            "of the original's: our weighted-QP controller does not know of the external "
            "forces (the seed's support-exploiting controller of its section 2 does), and "
            "2 x 5.2 N on the forearms is small against the robot's weight acting several "
            "centimetres behind the heels at the release.")  # fmt: skip
    text.append(
        "Why numbers may differ in general: a fall makes the original's cost large and that "
        "cost is every percentage's denominator, so the percentages depend on how a fallen "
        "robot is simulated; the seat (bench, thigh boxes, settling), the contact model and "
        "the controller are our own re-implementation, not the seed's Gazebo set-up."
    )
    return "\n\n".join(text)


def write_standing_report(url: str, study_ids: list[int], out: Path, command: str,
                          snapshots: bool = True) -> Path:
    """Write `out`/README.md and its figures for the standing studies; returns its path."""
    out.mkdir(parents=True, exist_ok=True)
    studies = load_studies(url, study_ids)
    grouped = group(studies)
    mark = marks(studies[0])
    com_names = com_figures(url, grouped, out, mark)
    solvers = list(grouped)
    standing_costs_figure(out / "standing_costs.png", solvers,
                          {s: percent(p) for s, p in grouped.items()},
                          seed.STANDING_TOTAL_PERCENT)  # fmt: skip
    cost_rows = []
    for solver, pair in grouped.items():
        percents = percent(pair)
        for case in CASES[1:]:
            if case in percents:
                reference = seed.STANDING_TOTAL_PERCENT.get(case)
                cost_rows.append([SOLVER_LABEL.get(solver, solver), LABEL[case],
                                  *(num(percents[case][c], 1) for c in COMPONENTS),
                                  num(reference, 1)])  # fmt: skip
    items = checks(grouped)
    parts = [
        f"# Sit-to-stand studies {', '.join(str(i) for i in study_ids)}",
        generated_line(command),
        "## Run",
        table(["study", "solver", "support", "state", "reason", "evaluations", "best",
               "wall time", "rollout time (sum)"], study_rows(studies)),
        "## Outcomes",
        "Original = the study's first rollout (the seated CoM as middle waypoint), optimized = "
        "its best. Times in seconds; a fall is recorded and the rollout runs on to its limit.",
        table(["solver", "motion", "evaluation", "middle CoM waypoint (m)", "stood", "fell at",
               "z = 0.5 m at", "j_c", "% of original j_c"], outcome_rows(grouped)),
        "## CoM against time (seed Fig. 6 and 9)",
        "Red dashed: the thigh contacts leave the controller; a cross marks a fall (dotted "
        "after it); green: the toe, heel and bench x, and z = 0.5 m.",
        *(f"![CoM]({name})" for name in com_names),
        "## Costs in percent of the original (seed Fig. 8)",
        "Each component time-averaged and divided by the original (no support) rollout's; "
        "the seed's j_c as black diamonds.",
        "![costs](standing_costs.png)",
        table(["solver", "motion", *(f"{c} %" for c in COMPONENTS), "seed j_c %"], cost_rows),
        "## Time to reach z = 0.5 m",
        table(["solver", "motion", "without support (s)", "with support (s)", "ratio"],
              height_rows(grouped)),
        "## Goals",
        table(["goal (issue 7)", "held", "ours"],
              [[s, {True: "yes", False: "**no**", None: "no data"}[h], n] for s, h, n in items]),
    ]  # fmt: skip
    if snapshots:
        for solver, pair in grouped.items():
            rollouts = motions(pair)
            name = f"standing_snapshots_{solver}.png"
            strip(url, pair["plain"].study, [(LABEL[c], rollouts[c]) for c in CASES
                                             if c in rollouts], out / name,
                  f"sit-to-stand, {SOLVER_LABEL.get(solver, solver)}")  # fmt: skip
            parts += [f"## Snapshots, {SOLVER_LABEL.get(solver, solver)} (seed Fig. 10)",
                      f"![snapshots]({name})"]
    parts += ["## Comparison with the seed", comparison(url, grouped, items)]
    export = export_studies(url, study_ids)
    (out / "studies.json").write_text(json.dumps(export, indent=1, default=str) + "\n")
    parts.append("The studies' and rollouts' rows (no replay data) are in "
                 "[studies.json](studies.json).")
    path = out / "README.md"
    path.write_text("\n\n".join(parts) + "\n")
    return path
