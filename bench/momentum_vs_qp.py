"""Two-stage momentum controller (seed section 2) against the weighted QP (issue 6's figures).

Sit-to-stand at the middle waypoint (0.05, -0.11, 0.36), default 100 Hz control:

- time to reach z = 0.5 m (absolute, and after the thigh release at 2.0 s), without and with
  the 5.23 N forearm support, for both controllers;
- per-tick time of each controller's `compute` over those rollouts (median, p95);
- the helping term of eq. 6: a helper lifting the pelvis with `--lift` N, the momentum
  controller exploiting it (alpha <= 0 kept) or cancelling it (eq. 4 alone), with the
  integral of V (eq. 4) over the rollout.

Run: .venv/bin/python -m bench.momentum_vs_qp [--json] [--lift 40]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from core.control.momentum import MomentumController
from core.scenarios.standing import RELEASE_TIME, Standing

MIDDLE = (0.05, -0.11, 0.36)
CONTROLLERS = ("weighted_qp", "momentum")


class LiftedStanding(Standing):
    """Sit-to-stand with a constant world force on the pelvis (a helper lifting)."""

    def __init__(self, lift: np.ndarray, **kwargs):
        super().__init__(**kwargs)
        self.lift = np.asarray(lift, float)

    def reset_controller(self, setup):
        super().reset_controller(setup)
        setup.sim.set_body_force("root_link", self.lift)


def timed_run(scenario: Standing, theta=MIDDLE) -> tuple[dict, np.ndarray, np.ndarray]:
    """One rollout: its summary, the tick times (us) of `compute`, and V per tick (momentum)."""
    ctrl = scenario.setup.controller
    compute, ticks, lyapunov = ctrl.compute, [], []

    def timed(q, v):
        started = time.perf_counter_ns()
        command = compute(q, v)
        ticks.append((time.perf_counter_ns() - started) / 1e3)
        if isinstance(ctrl, MomentumController):
            lyapunov.append(ctrl.servo.lyapunov)
        return command

    ctrl.compute = timed
    try:
        summary = scenario.run(theta).summary
    finally:
        del ctrl.compute
    return summary, np.array(ticks), np.array(lyapunov)


def _rise(summary: dict) -> dict:
    t = summary["time_to_height"]
    return {"stood": summary["stood"], "fell": summary["fell"], "time_to_height": t,
            "after_release": None if t is None else t - RELEASE_TIME,
            "qp_failures": summary["qp_failures"]}


def measure(lift: float = 40.0) -> dict:
    rises, ticks = {}, {}
    for name in CONTROLLERS:
        all_ticks = []
        for support in (False, True):
            summary, tick_us, _ = timed_run(Standing(support=support, controller=name))
            rises[f"{name}{' +support' if support else ''}"] = _rise(summary)
            all_ticks.append(tick_us)
        us = np.concatenate(all_ticks)
        ticks[name] = {"median": float(np.median(us)), "p95": float(np.percentile(us, 95)),
                       "ticks": int(us.size)}
    helped = {}
    for label, force, exploit in (("no lift", 0.0, True), ("lift, exploited", lift, True),
                                  ("lift, cancelled", lift, False)):
        scenario = LiftedStanding((0.0, 0.0, force), controller="momentum")
        scenario.setup.controller.servo.exploit_support = exploit
        summary, _, lyapunov = timed_run(scenario)
        helped[label] = _rise(summary) | {"integral_V": float(lyapunov.sum()
                                                                / scenario.control_rate)}
    return {"middle": list(MIDDLE), "rise": rises, "tick_us": ticks, "lift_N": lift,
            "helper": helped}


def report(result: dict) -> str:
    lines = [f"sit-to-stand, middle waypoint {result['middle']}",
             f"{'run':<24}{'stood':>6}{'t(z=0.5) s':>12}{'after release':>15}{'QP fails':>10}"]
    rows = list(result["rise"].items())
    lines += [_row(name, r) for name, r in rows]
    lines.append(f"{'controller tick':<24}{'median us':>12}{'p95 us':>10}")
    lines += [f"{name:<24}{t['median']:>12.0f}{t['p95']:>10.0f}"
              for name, t in result["tick_us"].items()]
    lines.append(f"momentum controller, helper lifting the pelvis with {result['lift_N']:.0f} N")
    lines.append(f"{'run':<24}{'stood':>6}{'t(z=0.5) s':>12}{'after release':>15}{'QP fails':>10}"
                 f"{'int V':>9}")
    lines += [_row(name, r) + f"{r['integral_V']:>9.1f}" for name, r in result["helper"].items()]
    return "\n".join(lines)


def _row(name: str, r: dict) -> str:
    t = "-" if r["time_to_height"] is None else f"{r['time_to_height']:.2f}"
    after = "-" if r["after_release"] is None else f"{r['after_release']:.2f}"
    return f"{name:<24}{str(r['stood']):>6}{t:>12}{after:>15}{r['qp_failures']:>10}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--lift", type=float, default=40.0, help="pelvis lift (N)")
    args = parser.parse_args(argv)
    result = measure(args.lift)
    print(json.dumps(result) if args.json else report(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
