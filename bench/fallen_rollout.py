"""Wall time and costs of fallen rollouts against the QP's iteration cap after the fall.

After a fall the rollout runs on to the time limit and most ticks' QPs are infeasible: ProxSuite
proves most of them so in a few outer iterations, but some run to the iteration cap (the tick
then holds the previous torques), and in some fallen rollouts many do. The
rollouts here all fall: six reaching rollouts at corners of theta's bounds (REACHES) and the
original sit-to-stand (theta0, no support). Each runs with every cap in `--caps` (200 is the
controller's own `max_iter`, i.e. no lowering), `--repeats` times; the figures are the median
wall time and the relative change of j_c and of each of its terms (as they enter j_c) against
cap 200.

Run: .venv/bin/python -m bench.fallen_rollout [--caps 200,50,20,10,5] [--repeats 5]
     [--loop compiled|python] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

from core.scenarios import make_scenario

TARGET = (0.42, -0.05, 0.30)
SWEEP_TARGETS = Path(__file__).resolve().parents[1] / "results/runs/targets_every_5th.json"
REACHES = [(None, (0, 0, 1)), (None, (1, 0, 0)), (None, (1, 1, 1)),
           (1, (1, 1, 0)), (5, (1, 1, 0)), (2, (0, 0, 1))]
"""(target, corner of theta's bounds: 0 lower, 1 upper per axis): TARGET (None), or the target
of that index in SWEEP_TARGETS. The last three are the slowest fallen rollouts of a search over
two corners, (lo x, lo y, hi z) and (hi x, hi y, lo z), of that file's first eight targets
(13.6, 12.3 and 6.4 s at cap 200; the other 13, all fallen, took 0.8-4.3 s)."""
BASE_CAP = 200


def cases():
    """(name, scenario, theta) of the fallen rollouts."""
    sweep = json.loads(SWEEP_TARGETS.read_text())
    for index, pick in REACHES:
        target = TARGET if index is None else tuple(sweep[index])
        scenario = make_scenario("reaching", target=target)
        theta = np.array([(scenario.lower, scenario.upper)[p][i] for i, p in enumerate(pick)])
        corner = ", ".join(f"{('lo', 'hi')[p]} {axis}"
                           for p, axis in zip(pick, "xyz", strict=True))
        yield f"reach ({', '.join(f'{c:.2f}' for c in target)}) at ({corner})", scenario, theta
    standing = make_scenario("standing")
    yield "sit-to-stand (theta0)", standing, standing.theta0


def terms(rollout) -> dict[str, float]:
    cost = rollout.cost
    return {"total": cost.total, **cost.convention.components(cost)}


def measure(caps: list[int], repeats: int, compiled: bool = True) -> list[dict]:
    """One row per (rollout, cap); the repeats cycle through the caps, so that a drift in the
    machine's speed reaches every cap alike."""
    rows = []
    for name, scenario, theta in cases():
        scenario.visual = False
        scenario.compiled = compiled
        runs = {cap: [] for cap in caps}
        for _ in range(repeats):
            for cap in caps:
                scenario.fallen_max_iter = cap
                runs[cap].append(scenario.run(theta))
        for cap in caps:
            done = runs[cap]
            costs = [terms(r) for r in done]
            first = done[0].summary
            rows.append({
                "rollout": name, "theta": theta.round(4).tolist(), "cap": cap,
                "fell": all(r.summary["fell"] for r in done), "fall_time": first["fall_time"],
                "t_end": first["t_end"], "loop": first["loop"],
                "wall_s": statistics.median(r.summary["wall_s"] for r in done),
                "walls": [round(r.summary["wall_s"], 3) for r in done],
                "qp_failures": first["qp_failures"], "ticks": first["control_ticks"],
                "costs": costs[0], "repeatable": all(c == costs[0] for c in costs),
            })
            print(f"  {name} cap {cap}: {rows[-1]['walls']} s", file=sys.stderr, flush=True)
    return rows


def relative(rows: list[dict]) -> None:
    """Each row's cost changes against the same rollout at BASE_CAP (in place)."""
    base = {r["rollout"]: r for r in rows if r["cap"] == BASE_CAP}
    for r in rows:
        ref = base.get(r["rollout"])
        r["change"] = None if ref is None else {
            k: (v - ref["costs"][k]) / abs(ref["costs"][k]) if ref["costs"][k] else 0.0
            for k, v in r["costs"].items()}
        r["speedup"] = None if ref is None else ref["wall_s"] / r["wall_s"]


def report(rows: list[dict]) -> str:
    lines = ["| rollout | cap | fell at (s) | QP failures / ticks | wall (s, median) | speed-up "
             "| j_c | tracking | goal | energy |", "|---" * 10 + "|"]
    for r in rows:
        ch = r["change"] or {}
        pct = [f"{100 * ch[k]:+.2f} %" if k in ch else "-"
               for k in ("total", "tracking", "goal", "energy")]
        speedup = f"{r['speedup']:.1f} x" if r["speedup"] else "-"
        lines.append(f"| {r['rollout']} | {r['cap']} | {r['fall_time']:.2f} | "
                     f"{r['qp_failures']} / {r['ticks']} | {r['wall_s']:.2f} | {speedup} | "
                     + " | ".join(pct) + " |")
    for cap in sorted({r["cap"] for r in rows}, reverse=True):
        at = [r for r in rows if r["cap"] == cap]
        worst = max(abs(r["change"]["total"]) for r in at)
        lines.append(f"cap {cap}: median wall {statistics.median(r['wall_s'] for r in at):.2f} s "
                     f"over the {len(at)} rollouts, largest |j_c change| {100 * worst:.2f} %")
    if not all(r["repeatable"] and r["fell"] for r in rows):
        lines.append("WARNING: a rollout did not fall, or its costs differed between repeats")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--caps", default="200,50,20,10,5")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--loop", choices=("compiled", "python"), default="compiled")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    caps = [int(c) for c in args.caps.split(",")]
    if BASE_CAP not in caps:
        caps.insert(0, BASE_CAP)
    rows = measure(caps, args.repeats, args.loop == "compiled")
    relative(rows)
    print(json.dumps(rows, indent=1) if args.json else report(rows))


if __name__ == "__main__":
    main()
