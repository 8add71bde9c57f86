"""Latency of one BO ask (GP fit + acquisition search) at 10, 25 and 50 observations, for the
skopt preset (LCB and EI) and the original one (and its first ask, on the original alone);
then where the original preset's ask spends its CPU time at 50 observations: the GP fit (10
restarts), the LCB evaluations, and pycma's own loop (the rest of its ~10000 evaluations).

Run: .venv/bin/python bench/bo_ask_latency.py
"""

from __future__ import annotations

import os
import time

import numpy as np

from core.solvers import bo_original, make_solver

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


def one_ask(n_observations: int, seed: int, preset: str, options: dict) -> tuple[float, float]:
    """Wall and CPU seconds of one ask after n observations drawn from the seed.

    CPU time is what an ask costs; wall time also counts waiting for a busy machine.
    """
    rng = np.random.default_rng(seed)
    thetas = LOWER + (UPPER - LOWER) * rng.random((n_observations, 3))
    thetas[0] = X0
    solver = make_solver("bo", LOWER, UPPER, X0, seed, preset=preset, **options,
                         history=[(theta, bowl(theta)) for theta in thetas])
    start, start_cpu = time.perf_counter(), time.process_time()
    solver.ask()
    return time.perf_counter() - start, time.process_time() - start_cpu


def latencies(n_observations: int, preset: str, options: dict) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU seconds per ask, each from a different seed and set of observations."""
    return np.array([one_ask(n_observations, seed, preset, options)
                     for seed in range(REPEATS)]).T  # fmt: skip


def original_breakdown(n_observations: int = 50) -> dict[str, np.ndarray]:
    """CPU seconds per ask of the original preset: GP fit, LCB calls, pycma, and the calls."""
    parts = {"fit": [], "lcb": [], "pycma": [], "lcb calls": []}
    fit, lcb = bo_original.fit_gp, bo_original.lower_confidence_bound
    spent = {"fit": 0.0, "lcb": 0.0, "calls": 0}

    def timed(name, function):
        def call(*args):
            start = time.process_time()
            try:
                return function(*args)
            finally:
                spent[name] += time.process_time() - start
                spent["calls"] += name == "lcb"
        return call

    bo_original.fit_gp, bo_original.lower_confidence_bound = timed("fit", fit), timed("lcb", lcb)
    try:
        for seed in range(REPEATS):
            spent.update(fit=0.0, lcb=0.0, calls=0)
            _, cpu = one_ask(n_observations, seed, "original", {})
            parts["fit"].append(spent["fit"])
            parts["lcb"].append(spent["lcb"])
            parts["pycma"].append(cpu - spent["fit"] - spent["lcb"])
            parts["lcb calls"].append(spent["calls"])
    finally:
        bo_original.fit_gp, bo_original.lower_confidence_bound = fit, lcb
    return {name: np.array(values) for name, values in parts.items()}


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
    parts = original_breakdown()
    print("original preset at 50 observations, CPU ms per ask (median): " + ", ".join(
        f"{name} {np.median(values) * (1 if name == 'lcb calls' else 1e3):.0f}"
        for name, values in parts.items()))


if __name__ == "__main__":
    main()
