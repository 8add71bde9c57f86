"""Specs run at the built-ins' speed: the compiled loop's real-time factor of reaching and
standing as built-in classes and as their shipped specs (the same rollouts), and of the
6-parameter left-hand reach spec.

The built-in's and the spec's rollouts alternate, theta by theta, so that a machine whose load
drifts slows both alike. Run: .venv/bin/python bench/spec_speed.py (prints medians).
"""

from __future__ import annotations

import pathlib
import statistics

import numpy as np
import yaml

from core.scenarios import make_scenario
from core.scenarios.export import builtin_spec

REPEATS = 9
SPECS = pathlib.Path(__file__).parents[1] / "core" / "data" / "specs"
STANDS = (-0.0057, -0.0898, 0.398)
"""A middle waypoint from which the supported robot stands (no fall)."""


def thetas(scenario, theta=None) -> list[np.ndarray]:
    """REPEATS thetas on the segment from theta (default the original) toward the box's
    centre: each plans its own CoM trajectory, as a study's rollouts do."""
    theta = scenario.theta0 if theta is None else np.asarray(theta)
    centre = (scenario.lower + scenario.upper) / 2
    return [theta + (centre - theta) * k / (2 * REPEATS) for k in range(REPEATS)]


def paired(builtin, spec, theta=None) -> tuple[list[float], list[float]]:
    """Real-time factors of the two scenarios' rollouts, alternating at each theta."""
    for scenario in (builtin, spec):
        scenario.visual = False
        scenario.run(scenario.theta0 if theta is None else np.asarray(theta))  # warm
    out = ([], [])
    for t in thetas(builtin, theta):
        for k, scenario in enumerate((builtin, spec)):
            out[k].append(scenario.run(t).summary["rtf"])
    return out


def main() -> None:
    cases = [
        ("reaching", make_scenario("reaching", target=(0.36, -0.23, 0.5)),
         make_scenario("spec", spec=builtin_spec("reaching")), None),
        ("standing+support", make_scenario("standing", support=True),
         make_scenario("spec", spec=builtin_spec("standing", support=True)), STANDS),
    ]
    print(f"{'case':18s} {'built-in RTF':>13s} {'spec RTF':>9s} {'spec/built-in':>14s}"
          "  (medians; ratio: median of the paired ratios)")
    for name, builtin, spec, theta in cases:
        b, s = paired(builtin, spec, theta)
        ratio = statistics.median(y / x for x, y in zip(b, s, strict=True))
        print(f"{name:18s} {statistics.median(b):13.1f} {statistics.median(s):9.1f} "
              f"{ratio:14.3f}")
    left = make_scenario("spec", spec=yaml.safe_load((SPECS / "left_reach.yaml").read_text()))
    left.visual = False
    rtfs = [left.run(t).summary["rtf"] for t in thetas(left)]
    print(f"{'left_reach (6-D)':18s} {'':13s} {statistics.median(rtfs):9.1f}")


if __name__ == "__main__":
    main()
