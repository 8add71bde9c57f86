"""Queue and store overhead per rollout, as a share of the rollout's own time.

The same study (target, solver, seed, budget) runs twice: in-process through core's serial
loop (`core.study.run_study`, scenario built beforehand), and through the service (REST,
broker, one warm worker, database). For each, elapsed minus summed simulation time is what
the run spent elsewhere (trajectory planning, solver asks, ...); the service's overhead is the
difference of the two, per rollout, against the mean simulation time of a rollout.

Both runs see the same CPU noise only approximately (the difference is small against it), so
each pair is repeated and the median is reported.

Run: .venv/bin/python bench/service_overhead.py [--deployment embedded|scaleout] [--budget N]
     [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from service_common import deployment, study_timing, wait_done

from core.scenarios import make_scenario
from core.solvers import make_solver
from core.study import TCOStudy, run_study

TARGET = [0.36, -0.23, 0.5]
SEED = 5


def serial(solver_name: str, budget: int) -> dict:
    scenario = make_scenario("reaching", target=TARGET)
    scenario.run(scenario.theta0)  # build the scenario and warm caches; not counted
    solver = make_solver(solver_name, scenario.lower, scenario.upper, scenario.theta0, SEED)
    study = TCOStudy(solver, scenario.theta0, budget=budget)
    walls: list[float] = []

    def evaluate(theta):
        rollout = scenario.run(theta)
        walls.append(rollout.summary["wall_s"])
        return (None if rollout.failed else rollout.cost.total), None

    started = time.perf_counter()
    result = run_study(study, evaluate)
    return {"elapsed_s": time.perf_counter() - started, "rollouts": len(result.history),
            "wall_s": sum(walls)}  # fmt: skip


def service(api, url: str, solver_name: str, budget: int) -> dict:
    body = {"scenario": "reaching", "solver": solver_name, "target": TARGET, "seed": SEED,
            "budget": budget}  # fmt: skip
    study = api.post("/studies", body)
    wait_done(api, f"/studies/{study['id']}")
    return study_timing(url, [study["id"]])


def overhead(solver_name: str, direct: dict, served: dict) -> float:
    """Print one pair; return the service's overhead as a share of a rollout's time."""
    n = served["rollouts"]
    assert n == direct["rollouts"], (n, direct["rollouts"])
    other_direct = direct["elapsed_s"] - direct["wall_s"]
    other_served = served["elapsed_s"] - served["wall_s"]
    per_rollout = (other_served - other_direct) / n
    mean_wall = served["wall_s"] / n
    print(f"{solver_name:6} {n:3d} rollouts | serial {direct['elapsed_s']:6.1f} s "
          f"(sim {direct['wall_s']:6.1f}) | service {served['elapsed_s']:6.1f} s "
          f"(sim {served['wall_s']:6.1f}) | overhead {1000 * per_rollout:6.1f} ms/rollout "
          f"= {100 * per_rollout / mean_wall:5.1f} % of a rollout ({1000 * mean_wall:.0f} ms)")
    return per_rollout / mean_wall


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--deployment", choices=["embedded", "scaleout"], default="embedded")
    parser.add_argument("--budget", type=int, default=22)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"deployment: {args.deployment}, 1 worker, target {TARGET}, budget {args.budget}")
    with deployment(args.deployment, workers=1) as (settings, api):
        warm = {"scenario": "reaching", "solver": "bo", "target": [0.3, -0.2, 0.6], "budget": 2}
        wait_done(api, f"/studies/{api.post('/studies', warm)['id']}")  # worker imports, caches
        shares: dict[str, list[float]] = {"cmaes": [], "bo": []}
        for _ in range(args.repeat):
            for solver_name, found in shares.items():
                served = service(api, settings.db_url, solver_name, args.budget)
                found.append(overhead(solver_name, serial(solver_name, args.budget), served))
        for solver_name, found in shares.items():
            print(f"{solver_name}: median overhead {100 * statistics.median(found):.1f} % of a "
                  f"rollout over {len(found)} pairs")


if __name__ == "__main__":
    main()
