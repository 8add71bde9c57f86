"""CPU time of one weighted-QP control tick, Python and compiled, on a replay of fixed states.

The reference reach's first 3 s at 100 Hz are recorded once (states and task references); both
controllers then compute every recorded tick, in batches, timed with the thread's CPU clock.
The minimum over the batches is the figure: other processes on the machine only ever add time,
and the same states make two builds of the code comparable (run it in each, one after the
other, a few times). bench/control_tick.py gives wall-clock stage times on a live loop instead.

Run: .venv/bin/python -m bench.tick_replay [--batches 40] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from core.scenarios.reaching import Reaching

TARGET = (0.36, -0.23, 0.50)
TICKS = 300


def record(scenario: Reaching) -> list[tuple]:
    """(q, v, {task: reference}) of the Python loop's first TICKS ticks."""
    setup = scenario.setup
    sim, ctrl, tasks = setup.sim, setup.controller, setup.tasks
    trajectories = scenario.trajectories(scenario.theta0, setup)
    sim.reset(setup.q0)
    scenario.reset_controller(setup)
    states = []
    for _ in range(TICKS):
        q, v = sim.state()
        for name, traj in trajectories.items():
            tasks[name].set_reference(*traj.sample(sim.time))
        states.append((q.copy(), v.copy(),
                       {name: tasks[name].reference.copy() for name in trajectories}))
        sim.step(ctrl.compute(q, v).tau, scenario.steps_per_tick)
    return states


def measure(batches: int = 40) -> dict:
    scenario = Reaching(TARGET)
    scenario.visual = False
    setup = scenario.setup
    ctrl, tasks = setup.controller, setup.tasks
    states = record(scenario)
    native = scenario._native(setup)
    native.start(scenario.trajectories(scenario.theta0, setup), scenario.cost_tasks, None,
                 "com", 0.1, setup.allowed_contacts)
    compiled = native.controller
    index = {name: native.names.index(name) for name in states[0][2]}

    def python_batch() -> None:
        scenario.reset_controller(setup)
        for q, v, references in states:
            for name, reference in references.items():
                tasks[name].reference[:] = reference
            ctrl.compute(q, v)

    def compiled_batch(compute: bool = True) -> None:
        compiled.reset()
        for q, v, references in states:
            for name, reference in references.items():
                compiled.set_reference(index[name], reference)
            if compute:
                compiled.compute(q, v)

    def per_tick(batch, *args) -> list[float]:
        out = []
        for _ in range(batches):
            started = time.thread_time_ns()
            batch(*args)
            out.append((time.thread_time_ns() - started) / TICKS / 1e3)
        return out

    python, native_ticks = per_tick(python_batch), per_tick(compiled_batch)
    references = min(per_tick(compiled_batch, False))  # handing the references over, alone
    return {"ticks": TICKS, "batches": batches,
            "python_us": {"min": min(python), "median": float(np.median(python))},
            "compiled_us": {"min": min(native_ticks) - references,
                            "median": float(np.median(native_ticks)) - references}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=40)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = measure(args.batches)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"tick CPU time over {result['batches']} batches of {result['ticks']} ticks: "
              f"Python min {result['python_us']['min']:.1f} us (median "
              f"{result['python_us']['median']:.1f}), compiled min "
              f"{result['compiled_us']['min']:.1f} us (median "
              f"{result['compiled_us']['median']:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
