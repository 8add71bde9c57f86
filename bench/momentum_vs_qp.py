"""Two-stage momentum controller (seed section 2) against the weighted QP (issue 6's figures).

Sit-to-stand at the middle waypoint (0.05, -0.11, 0.36), default 100 Hz control:

- time to reach z = 0.5 m (absolute, and after the thigh release at 2.0 s), without and with
  the 5.23 N forearm support, for both controllers;
- per-tick time of each controller's `compute` over those rollouts (median, p95), wall and
  thread CPU time;
- the helping term of eq. 6: a helper lifting the pelvis with `--lift` N, the momentum
  controller exploiting it (alpha <= 0 kept) or cancelling it (eq. 4 alone), with the
  integral of V (eq. 4) over the rollout.

Run: .venv/bin/python -m bench.momentum_vs_qp [--json] [--lift 40]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from core.control.momentum import MomentumController
from core.rollout import Rollout
from core.scenarios.standing import RELEASE_TIME, Standing

MIDDLE = (0.05, -0.11, 0.36)
CONTROLLERS = ("weighted_qp", "momentum")


class LiftedStanding(Standing):
    """Sit-to-stand with the momentum controller and a constant world force on the pelvis (a
    helper lifting). On the pelvis, the force's generalised force is on the floating base
    alone, so the wrench at the CoM that the controller measures is all that acts.
    exploit_support=False: the controller cancels it (eq. 4's servo alone)."""

    def __init__(self, lift, exploit_support: bool = True):
        super().__init__(controller="momentum")
        self.lift = np.asarray(lift, float)
        self.setup.controller.servo.exploit_support = exploit_support

    def reset_controller(self, setup):
        super().reset_controller(setup)
        setup.sim.set_body_force("root_link", self.lift)


def traced_run(scenario: Standing, theta=MIDDLE) -> tuple[Rollout, dict[str, np.ndarray]]:
    """One rollout and its per-tick trace: `compute` wall and thread CPU times (us), and for
    the momentum controller V of eq. 4 and alpha of eq. 5c."""
    ctrl = scenario.setup.controller
    scenario.compiled = False  # the Python loop, whose ticks can be traced
    compute, rows = ctrl.compute, []
    momentum = isinstance(ctrl, MomentumController)

    def traced(q, v):
        started, cpu = time.perf_counter_ns(), time.thread_time_ns()
        command = compute(q, v)
        times = ((time.perf_counter_ns() - started) / 1e3, (time.thread_time_ns() - cpu) / 1e3)
        rows.append(times + ((ctrl.servo.lyapunov, ctrl.servo.alpha) if momentum else ()))
        return command

    ctrl.compute = traced
    try:
        rollout = scenario.run(theta)
    finally:
        del ctrl.compute
    columns = np.array(rows).T
    return rollout, dict(zip(("tick_us", "tick_cpu_us", "V", "alpha"), columns, strict=False))


def _rise(summary: dict) -> dict:
    t = summary["time_to_height"]
    return {"stood": summary["stood"], "fell": summary["fell"], "time_to_height": t,
            "after_release": None if t is None else t - RELEASE_TIME,
            "qp_failures": summary["qp_failures"]}


def measure(lift: float = 40.0) -> dict:
    rises, ticks = {}, {}
    for name in CONTROLLERS:
        traces = []
        for support in (False, True):
            rollout, trace = traced_run(Standing(support=support, controller=name))
            rises[f"{name}{' +support' if support else ''}"] = _rise(rollout.summary)
            traces.append(trace)
        ticks[name] = {"ticks": sum(len(t["tick_us"]) for t in traces)}
        for key in ("tick_us", "tick_cpu_us"):
            us = np.concatenate([t[key] for t in traces])
            ticks[name] |= {f"{key}_median": float(np.median(us)),
                            f"{key}_p95": float(np.percentile(us, 95))}
    helped = {}
    for label, force, exploit in (("no lift", 0.0, True), ("lift, exploited", lift, True),
                                  ("lift, cancelled", lift, False)):
        scenario = LiftedStanding((0.0, 0.0, force), exploit_support=exploit)
        rollout, trace = traced_run(scenario)
        helped[label] = _rise(rollout.summary) | {"integral_V": float(trace["V"].sum()
                                                                        / scenario.control_rate)}
    return {"middle": list(MIDDLE), "rise": rises, "tick_us": ticks, "lift_N": lift,
            "helper": helped, "load_average": os.getloadavg()[0]}


def report(result: dict) -> str:
    lines = [f"sit-to-stand, middle waypoint {result['middle']}",
             f"{'run':<24}{'stood':>6}{'t(z=0.5) s':>12}{'after release':>15}{'QP fails':>10}"]
    rows = list(result["rise"].items())
    lines += [_row(name, r) for name, r in rows]
    lines.append(f"{'controller tick (us)':<24}{'wall median':>12}{'p95':>8}{'CPU median':>12}"
                 f"{'p95':>8}")
    lines += [f"{name:<24}{t['tick_us_median']:>12.0f}{t['tick_us_p95']:>8.0f}"
              f"{t['tick_cpu_us_median']:>12.0f}{t['tick_cpu_us_p95']:>8.0f}"
              for name, t in result["tick_us"].items()]
    lines.append(f"(wall includes preemption by other load: {result['load_average']:.1f} "
                 "runnable on average; thread CPU time does not)")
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
