"""Specs run at the built-ins' speed: the compiled loop's real-time factor of reaching and
standing as built-in classes and as their shipped specs (the same rollouts), and of the
6-parameter left-hand reach spec.

Run: .venv/bin/python bench/spec_speed.py   (prints medians over REPEATS rollouts each)
"""

from __future__ import annotations

import pathlib
import statistics

import numpy as np
import yaml

from core.scenarios import make_scenario
from core.scenarios.export import builtin_spec

REPEATS = 7
SPECS = pathlib.Path(__file__).parents[1] / "core" / "data" / "specs"
STANDS = (-0.0057, -0.0898, 0.398)
"""A middle waypoint from which the supported robot stands (no fall)."""


def rtf(scenario, theta=None) -> tuple[float, float]:
    """(median real-time factor, median wall seconds) of rollouts at REPEATS thetas on the
    segment from theta (default the original) to the box's centre: each plans its own CoM
    trajectory, as a study's rollouts do."""
    scenario.visual = False
    theta = scenario.theta0 if theta is None else np.asarray(theta)
    centre = (scenario.lower + scenario.upper) / 2
    scenario.run(theta)  # warm: set-up, compiled loop
    runs = [scenario.run(theta + (centre - theta) * k / (2 * REPEATS)).summary
            for k in range(1, REPEATS + 1)]
    return (statistics.median(s["rtf"] for s in runs),
            statistics.median(s["wall_s"] for s in runs))


def main() -> None:
    cases = [
        ("reaching", make_scenario("reaching", target=(0.36, -0.23, 0.5)),
         make_scenario("spec", spec=builtin_spec("reaching")), None),
        ("standing+support", make_scenario("standing", support=True),
         make_scenario("spec", spec=builtin_spec("standing", support=True)), STANDS),
    ]
    print(f"{'case':18s} {'built-in RTF':>13s} {'spec RTF':>9s} {'spec/built-in':>14s}")
    for name, builtin, spec, theta in cases:
        (b, bw), (s, sw) = rtf(builtin, theta), rtf(spec, theta)
        print(f"{name:18s} {b:13.1f} {s:9.1f} {s / b:14.3f}   (wall {bw:.3f} s vs {sw:.3f} s)")
    left = make_scenario("spec", spec=yaml.safe_load((SPECS / "left_reach.yaml").read_text()))
    r, w = rtf(left)
    print(f"{'left_reach (6-D)':18s} {'':13s} {r:9.1f}   (wall {w:.3f} s)")


if __name__ == "__main__":
    main()
