"""Latency of one BO ask (GP fit + acquisition search) at 10, 25 and 50 observations, for the
skopt preset (LCB and EI) and the original one (and its first ask, on the original alone).

Run: .venv/bin/python bench/bo_ask_latency.py
"""

from __future__ import annotations

import os
import time

import numpy as np

from core.solvers import make_solver

# The reaching CoM box and original CoM goal.
LOWER = np.array([-0.02, -0.16, 0.38])
UPPER = np.array([0.06, 0.02, 0.52])
X0 = np.array([0.015, -0.11, 0.51])
OBSERVATIONS = (10, 25, 50)
REPEATS = 10


def bowl(theta: np.ndarray) -> float:
    return float(np.sum(((theta - [0.03, -0.08, 0.43]) / (UPPER - LOWER)) ** 2))


CONFIGURATIONS = (("skopt", {"acquisition": "LCB"}), ("skopt", {"acquisition": "EI"}),
                  ("original", {}))


def latencies(n_observations: int, preset: str, options: dict) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU seconds per ask, each from a different seed and set of observations.

    CPU time is what an ask costs; wall time also counts waiting for a busy machine.
    """
    wall, cpu = [], []
    for seed in range(REPEATS):
        rng = np.random.default_rng(seed)
        thetas = LOWER + (UPPER - LOWER) * rng.random((n_observations, 3))
        thetas[0] = X0
        solver = make_solver("bo", LOWER, UPPER, X0, seed, preset=preset, **options,
                             history=[(theta, bowl(theta)) for theta in thetas])
        start, start_cpu = time.perf_counter(), time.process_time()
        solver.ask()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return np.array(wall), np.array(cpu)


def main() -> None:
    print(f"BO ask latency over {REPEATS} asks (ms); load average {os.getloadavg()[0]:.1f}")
    print(f"{'preset':>8} {'acquisition':>11} {'observations':>12} {'median':>8} {'p95':>8} "
          f"{'cpu median':>10}")
    for preset, options in CONFIGURATIONS:
        for n in ((1,) if preset == "original" else ()) + OBSERVATIONS:
            wall, cpu = (1e3 * x for x in latencies(n, preset, options))
            print(f"{preset:>8} {options.get('acquisition', 'LCB'):>11} {n:>12} "
                  f"{np.median(wall):8.1f} {np.percentile(wall, 95):8.1f} "
                  f"{np.median(cpu):10.1f}")


if __name__ == "__main__":
    main()
