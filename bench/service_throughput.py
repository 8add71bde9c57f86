"""Sweep throughput with 1 and 2 worker processes on this machine (goal: 2 workers >= 1.8x).

The same small reaching sweep (seeded random targets, both solvers) runs on a fresh
deployment with 1 worker, then with 2; throughput is rollouts finished per minute, from
the sweep's creation to its last study's end (database timestamps).

Run: .venv/bin/python bench/service_throughput.py [--targets 4] [--budget 12]
     [--deployment embedded|scaleout]
"""

from __future__ import annotations

import argparse

from service_common import deployment, study_timing, wait_done


def run(kind: str, workers: int, targets: int, budget: int) -> dict:
    with deployment(kind, workers) as (settings, api):
        warm = {"scenario": "reaching", "solver": "bo", "target": [0.3, -0.2, 0.6], "budget": 2}
        wait_done(api, f"/studies/{api.post('/studies', warm)['id']}")  # imports in one worker
        sweep = api.post("/sweeps", {"targets": {"random": targets, "seed": 7},
                                     "solvers": ["bo", "cmaes"], "budget": budget, "seed": 1})
        wait_done(api, f"/sweeps/{sweep['id']}")
        return study_timing(settings.db_url, sweep["study_ids"])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--deployment", choices=["embedded", "scaleout"], default="embedded")
    parser.add_argument("--targets", type=int, default=4)
    parser.add_argument("--budget", type=int, default=12)
    args = parser.parse_args()
    print(f"deployment: {args.deployment}; sweep: {args.targets} random targets x (bo, cmaes),"
          f" budget {args.budget}")  # fmt: skip
    rates = {}
    for workers in (1, 2):
        t = run(args.deployment, workers, args.targets, args.budget)
        rates[workers] = 60 * t["rollouts"] / t["elapsed_s"]
        print(f"{workers} worker(s): {t['rollouts']} rollouts in {t['elapsed_s']:.1f} s = "
              f"{rates[workers]:.1f} rollouts/min (mean simulation "
              f"{t['wall_s'] / t['rollouts']:.2f} s/rollout)")
    print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
