"""Energy audit of reaching rollouts (issue 13, section 3): where the torques go.

For the reference target (0.36, -0.23, 0.50): the original CoM goal, the best of a CMA-ES study
run here, and the seed's optimized goal, each rollout audited (core/analysis/energy.py) with the
QP's torque terms (REG_TAU, REG_SHEAR) and without them (the controller before). Printed: energy
per second by joint group, applied against the least torque of the same motion and the static
minimum, and the excess split by cause. Then the term's effect on j_c, energy's share of it and
tracking over every TARGET_STRIDE-th original target. Plots go to --out (results/energy).

Run: .venv/bin/python -m bench.energy_audit [--json] [--out results/energy]
"""

from __future__ import annotations

import argparse
import json
import pathlib

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from core.analysis.energy import Audit, audit
from core.control.controller import REG_FORCE, REG_SHEAR, REG_TAU
from core.costs import BETA, SAMPLE_PERIOD
from core.scenarios.reaching import Reaching
from core.scenarios.targets import original_targets
from core.solvers import make_solver
from core.study import TCOStudy, run_study

TARGET = (0.36, -0.23, 0.50)
SEED_GOAL = (0.032, -0.105, 0.427)
"""The CoM goal the seed's optimization found for TARGET (ORIGINAL_EXPERIMENTS.md)."""
STUDY_SEED = 1
TARGET_STRIDE = 10
CONTROLLERS = {"before": (0.0, REG_FORCE), "after": (REG_TAU, REG_SHEAR)}
"""(reg_tau, reg_shear) of each controller compared."""


def reaching(target, regs: tuple[float, float]) -> Reaching:
    """A reaching scenario whose controller (both loops) carries `regs`."""
    scenario = Reaching(target)
    scenario.visual = False
    ctrl = scenario.setup.controller
    ctrl.reg_tau, ctrl.reg_shear = regs
    return scenario


def best_of_study(regs: tuple[float, float]) -> tuple[np.ndarray, int]:
    """The best theta of a CMA-ES study on TARGET, and its number of evaluations."""
    scenario = reaching(TARGET, regs)
    solver = make_solver("cmaes", scenario.lower, scenario.upper, scenario.theta0, STUDY_SEED)
    study = TCOStudy(solver, scenario.theta0)

    def evaluate(theta):
        rollout = scenario.run(theta)
        return (None if rollout.failed else rollout.cost.total), None

    result = run_study(study, evaluate)
    return np.asarray(result.best_theta), len(result.history)


def outcome(scenario: Reaching, rollout) -> dict:
    """j_c, energy's share of it, the tasks' time-averaged costs, how the reach ended and how
    the feet held."""
    cost, s = rollout.cost, rollout.summary
    per_second = {f"tracking_{k}": v / cost.t_end for k, v in cost.tracking.items()}
    per_second |= {f"goal_{k}": v / cost.t_end for k, v in cost.goal.items()}
    return {"theta": s["theta"], "attained": s["attained"], "fell": s["fell"],
            "t_end": s["t_end"], "hand_error_final": s["hand_error_final"], "j_c": cost.total,
            "energy_per_s": cost.energy / cost.t_end,
            "energy_share": cost.energy / cost.t_end / cost.total} | per_second | feet(
                scenario, rollout.series["q"])


def feet(scenario: Reaching, q: np.ndarray) -> dict:
    """How far the soles slid (largest horizontal displacement, mm) and tilted (deg) from
    their first sample, over the samples q."""
    model = scenario.setup.robot.model
    data = model.createData()
    frames = [model.getFrameId(f"{side}_sole") for side in "lr"]
    where, tilt = [], []
    for qk in q:
        pin.framesForwardKinematics(model, data, qk)
        where.append([data.oMf[f].translation[:2].copy() for f in frames])
        tilt.append([data.oMf[f].rotation[2, 2] for f in frames])
    where = np.array(where)
    return {"feet_slide_mm": 1e3 * float(np.linalg.norm(where - where[0], axis=2).max()),
            "feet_tilt_deg": float(np.degrees(np.arccos(np.clip(np.min(tilt), -1, 1))))}


def audited(theta, regs: tuple[float, float]) -> tuple[Reaching, Audit]:
    scenario = reaching(TARGET, regs)
    return scenario, audit(scenario, np.asarray(theta, float))


def audit_record(scenario: Reaching, result: Audit) -> dict:
    tangential = np.linalg.norm(result.forces.reshape(len(result.t), -1, 3)[:, :, :2], axis=2)
    return outcome(scenario, result.rollout) | {
        "rates": result.rates(), "excess": result.excess(),
        "tangential_force_mean": float(tangential.sum(axis=1).mean()),
        "static_unbalanced_max": float(result.unbalanced.max())}


def target_sweep() -> list[dict]:
    """Every TARGET_STRIDE-th original target's original rollout, under each controller."""
    rows = []
    for target in original_targets()[::TARGET_STRIDE]:
        row = {"target": target.tolist()}
        for name, regs in CONTROLLERS.items():
            scenario = reaching(target, regs)
            row[name] = outcome(scenario, scenario.run(scenario.theta0))
        rows.append(row)
    return rows


def rate(tau: np.ndarray, cols) -> np.ndarray:
    """Energy per second at each sample: beta ||tau_cols||^2 / SAMPLE_PERIOD."""
    return BETA * np.sum(tau[:, cols] ** 2, axis=1) / SAMPLE_PERIOD


def plot_groups(audits: dict[str, dict[str, Audit]], path: pathlib.Path) -> None:
    """Energy rate beta ||tau_group||^2 / 10 ms over time: applied before and after, and the
    static minimum of each rollout's configurations."""
    cases = list(next(iter(audits.values())))
    columns = ["total", *next(iter(next(iter(audits.values())).values())).groups]
    fig, axes = plt.subplots(len(cases), len(columns), figsize=(4 * len(columns),
                                                                 3 * len(cases)), squeeze=False)
    styles = {"before": "C3", "after": "C0"}
    for i, case in enumerate(cases):
        for j, column in enumerate(columns):
            ax = axes[i, j]
            for name, color in styles.items():
                a = audits[name][case]
                cols = slice(None) if column == "total" else a.groups[column]
                ax.plot(a.t, rate(a.applied, cols), color=color, label=f"applied, {name}")
                ax.plot(a.t, rate(a.static, cols), color=color, ls=":",
                        label=f"static min., {name}")
            ax.set_title(f"{case}: {column}")
            ax.set_xlabel("t (s)")
            if j == 0:
                ax.set_ylabel("energy per second")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_joints(audits: dict[str, Audit], joint_names, path: pathlib.Path) -> None:
    """RMS torque per joint: applied before and after, the static minimum (before's q)."""
    fig, ax = plt.subplots(figsize=(12, 4))
    x = np.arange(len(joint_names))
    bars = [("applied, before", audits["before"].applied, "C3"),
            ("applied, after", audits["after"].applied, "C0"),
            ("static minimum", audits["before"].static, "0.5")]
    for k, (label, tau, color) in enumerate(bars):
        ax.bar(x + (k - 1) * 0.27, np.sqrt(np.mean(tau**2, 0)), 0.27, label=label, color=color)
    ax.set_xticks(x, joint_names, rotation=70, fontsize=8)
    ax.set_ylabel("RMS torque (N m)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def measure(out: pathlib.Path | None) -> dict:
    audits: dict[str, dict[str, Audit]] = {}
    studies = {}
    for name, regs in CONTROLLERS.items():
        best, evaluations = best_of_study(regs)
        studies[name] = {"best_theta": best.tolist(), "evaluations": evaluations}
        thetas = {"original": reaching(TARGET, regs).theta0, "best": best,
                  "seed_goal": np.array(SEED_GOAL)}
        audits[name] = {case: audited(theta, regs) for case, theta in thetas.items()}
    result = {"target": list(TARGET), "reg_tau": REG_TAU, "reg_shear": REG_SHEAR,
              "studies": studies,
              "audits": {name: {case: audit_record(*pair) for case, pair in cases.items()}
                         for name, cases in audits.items()},
              "targets": target_sweep()}
    audits = {name: {case: a for case, (_, a) in cases.items()} for name, cases in audits.items()}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        plot_groups({name: {c: cases[c] for c in ("original", "best")}
                     for name, cases in audits.items()}, out / "energy_by_group.png")
        joint_names = Reaching(TARGET).setup.robot.joint_names
        plot_joints({name: cases["original"] for name, cases in audits.items()}, joint_names,
                    out / "joints_original.png")
    return result


def report(result: dict) -> str:
    """Tables of the figures."""
    lines = [f"reference target {result['target']}; REG_TAU = {result['reg_tau']:g}, "
             f"REG_SHEAR = {result['reg_shear']:g}"]
    for name, study in result["studies"].items():
        lines.append(f"CMA-ES (seed {STUDY_SEED}), {name}: best theta "
                     f"{np.round(study['best_theta'], 4).tolist()} after "
                     f"{study['evaluations']} evaluations")
    lines.append("energy per second (beta sum ||tau||^2 / t_end): applied / least torque of "
                 "the same motion / static minimum")
    head = f"{'rollout':<22}{'group':<7}{'applied':>9}{'motion':>9}{'static':>9}"
    lines.append(head)
    for name, cases in result["audits"].items():
        for case, record in cases.items():
            for group in ("total", "legs", "torso", "arms"):
                r = [record["rates"][kind][group] for kind in ("applied", "motion", "static")]
                label = f"{case}, {name}" if group == "total" else ""
                lines.append(f"{label:<22}{group:<7}" + "".join(f"{v:>9.3f}" for v in r))
            e = record["excess"]
            lines.append(f"{'':<22}excess {e['excess']:.3f}: force distribution "
                         f"{e['force_distribution']:.3f}, dynamics {e['dynamics']:.3f}; j_c "
                         f"{record['j_c']:.3f}, energy share {record['energy_share']:.3f}, "
                         f"t_end {record['t_end']:.2f} s, attained {record['attained']}, hand "
                         f"error {record['hand_error_final'] * 100:.1f} cm")
            lines.append(f"{'':<22}tangential forces {record['tangential_force_mean']:.1f} N "
                         f"(mean of the sum), feet slid {record['feet_slide_mm']:.1f} mm, "
                         f"tilted {record['feet_tilt_deg']:.2f} deg; static balance missed by "
                         f"<= {record['static_unbalanced_max']:.2g}")
    lines.append(f"original rollouts of every {TARGET_STRIDE}th original target, before -> after:")
    lines.append(f"{'target':<24}{'energy/s':>16}{'share':>14}{'j_c':>16}{'hand track/s':>16}"
                 f"{'hand err cm':>14}{'feet mm':>14}  attained")
    for row in result["targets"]:
        b, a = row["before"], row["after"]
        lines.append(
            f"{str(np.round(row['target'], 3).tolist()):<24}"
            f"{b['energy_per_s']:>8.2f}{a['energy_per_s']:>8.2f}"
            f"{b['energy_share']:>7.2f}{a['energy_share']:>7.2f}"
            f"{b['j_c']:>8.2f}{a['j_c']:>8.2f}"
            f"{b['tracking_r_hand']:>8.3f}{a['tracking_r_hand']:>8.3f}"
            f"{b['hand_error_final'] * 100:>7.1f}{a['hand_error_final'] * 100:>7.1f}"
            f"{b['feet_slide_mm']:>7.1f}{a['feet_slide_mm']:>7.1f}"
            f"  {b['attained']} -> {a['attained']}")
    shares = {n: np.median([row[n]["energy_share"] for row in result["targets"]])
              for n in CONTROLLERS}
    lines.append("median energy share: " + ", ".join(f"{n} {v:.3f}" for n, v in shares.items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("results/energy"))
    args = parser.parse_args(argv)
    result = measure(args.out)
    print(json.dumps(result) if args.json else report(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
