"""Per-tick cost of the whole-body control loop, split by stage (issue 2's figures).

A balancing-and-reaching rollout (the reaching scenario towards a target near the hand, then
holding it) runs its controller at `rate` on 1 kHz physics; every control tick times the model
update, the QP build, the QP solve and the physics steps that follow it. The real-time factor
is given for this loop (the Python controller, stage by stage) and for the default reaching
rollout (`Scenario.run` at the default control rate, which also records and checks for falls),
the figure the sweeps live by: in the compiled loop (core.native) and in the Python one.

Run: `tcopt bench control [--json]` (or python -m core.bench.control_tick)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from core.scenarios.reaching import Reaching
from core.sim.scene import TIMESTEP

TARGET = (0.25, -0.22, 0.60)
STAGES = ("update", "build", "solve", "step")
ROLLOUT_REPEATS = 5


def measure(seconds: float = 3.0, rate: int = 1000, repeats: int = 3) -> dict:
    """Stage timings (us, median and p95 over the ticks) and the real-time factors.

    The loop runs `repeats` times and the run with the lowest median tick is reported (other
    processes on the machine only ever add time); `tick_medians_us` lists every run's.
    """
    if not (np.isfinite(seconds) and 0 < seconds <= 60):
        raise ValueError(f"seconds must be in (0, 60], got {seconds}")
    if not 1 <= repeats <= 20:
        raise ValueError(f"repeats must be in [1, 20], got {repeats}")
    scenario = Reaching(TARGET, control_rate=rate)
    runs = [_loop(scenario, seconds) for _ in range(repeats)]
    best = min(runs, key=lambda run: run["tick_us"]["median"])
    rollouts = rollout_rtfs()
    python = rollout_rtfs(compiled=False)
    return best | {
        "control_rate": rate,
        "repeats": repeats,
        "tick_medians_us": [run["tick_us"]["median"] for run in runs],
        "rollout_rtf": max(rollouts),
        "rollout_rtf_median": float(np.median(rollouts)),
        "python_rollout_rtf_median": float(np.median(python)),
    }


def _loop(scenario: Reaching, seconds: float) -> dict:
    """One timed balancing-and-reaching run from the initial state."""
    setup = scenario.setup
    sim, ctrl = setup.sim, setup.controller
    trajectories = scenario.trajectories(scenario.theta0, setup)
    steps = scenario.steps_per_tick
    ticks = round(seconds * scenario.control_rate)
    times = np.zeros((ticks, len(STAGES)), dtype=np.int64)
    sim.reset(setup.q0)
    scenario.reset_controller(setup)
    clock = time.perf_counter_ns
    started = clock()
    for k in range(ticks):
        q, v = sim.state()
        for name, traj in trajectories.items():
            setup.tasks[name].set_reference(*traj.sample(sim.time))
        t0 = clock()
        ctrl.update(q, v)
        t1 = clock()
        ctrl.build()
        t2 = clock()
        command = ctrl.solve()
        t3 = clock()
        sim.step(command.tau, steps)
        times[k] = (t1 - t0, t2 - t1, t3 - t2, clock() - t3)
    wall = (clock() - started) * 1e-9
    us = times / 1e3
    return {
        "ticks": ticks,
        "stages_us": {name: _stats(us[:, i]) for i, name in enumerate(STAGES)},
        "tick_us": _stats(us.sum(axis=1)),
        "qp_failures": ctrl.failures,
        "hand_error_final": scenario.hand_error(setup),
        "rtf": ticks * steps * TIMESTEP / wall,
    }


def rollout_rtfs(repeats: int = ROLLOUT_REPEATS, compiled: bool = True) -> list[float]:
    """Real-time factors of the default reaching rollout (after one warm-up run), in the
    compiled loop (core.native, what the service runs) or the Python reference loop."""
    scenario = Reaching(TARGET)
    scenario.compiled = compiled
    scenario.run(scenario.theta0)
    return [scenario.run(scenario.theta0).summary["rtf"] for _ in range(repeats)]


def _stats(values: np.ndarray) -> dict:
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95))}


def report(result: dict) -> str:
    """A short table of the figures."""
    lines = [f"control tick at {result['control_rate']} Hz, {result['ticks']} ticks "
             f"({result['qp_failures']} QP failures)",
             f"{'stage':<8}{'median us':>11}{'p95 us':>9}"]
    rows = [*result["stages_us"].items(), ("tick", result["tick_us"])]
    lines += [f"{name:<8}{s['median']:>11.1f}{s['p95']:>9.1f}" for name, s in rows]
    lines.append(f"best of {result['repeats']} runs; tick medians "
                 f"{', '.join(f'{m:.0f}' for m in result['tick_medians_us'])} us")
    lines.append(f"real-time factor: {result['rtf']:.1f} (this loop), "
                 f"{result['rollout_rtf']:.1f} (default reaching rollout, best of "
                 f"{ROLLOUT_REPEATS}; median {result['rollout_rtf_median']:.1f}; the Python "
                 f"reference loop: median {result['python_rollout_rtf_median']:.1f})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rate", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    result = measure(args.seconds, args.rate, args.repeats)
    print(json.dumps(result) if args.json else report(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
