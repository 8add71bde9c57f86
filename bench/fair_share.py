"""Fair share on 2 workers (issue 14, "Scheduling"): three figures, on a fresh stack each.

1. latency: a 200-study sweep (100 random targets x bo, cmaes) runs; five standalone BO
   studies are submitted one after another (each once the previous one has started and
   10 s have passed); the figure is the time from a study's creation (its POST) to its first
   rollout's start, both database timestamps. The sweep is cancelled once the five are in.
2. sweeps: two equal sweeps (the same 20 random targets x bo, cmaes, same seeds) are submitted
   together; the completed rollouts of each are counted every 30 s; the figure is the ratio
   of the two counts gained after the first minute (goal: within 10 %).
3. walltime: one small sweep (N random targets x bo, cmaes) runs alone to its end; run the
   same part on the code before the change (a checkout of it, `--part walltime`) on the same
   machine for the ratio.

Real reaching rollouts throughout (nothing shortened). Figures depend on the machine's load:
print `uptime` beside them.

Run: .venv/bin/python bench/fair_share.py [--part latency|sweeps|walltime|all]
     [--deployment embedded|scaleout] [--targets 6] [--duration 180]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from service_common import deployment, study_timing, wait_done
from sqlalchemy import func, select

from services.store.db import session_scope
from services.store.models import Rollout, Study

WARM = {"scenario": "reaching", "solver": "bo", "target": [0.3, -0.2, 0.6], "budget": 2}
STANDALONE_TARGETS = [[0.35, -0.25, 0.55], [0.3, -0.3, 0.7], [0.4, -0.15, 0.5],
                      [0.25, -0.35, 0.65], [0.38, -0.2, 0.45]]  # fmt: skip


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def first_start(url: str, study_id: int) -> float | None:
    """Seconds from the study's creation to its first rollout's start, once it started."""
    with session_scope(url) as session:
        study = session.get(Study, study_id)
        started = session.scalar(select(func.min(Rollout.started_at))
                                 .where(Rollout.study_id == study_id))  # fmt: skip
        return None if started is None else (started - study.created_at).total_seconds()


def wait_first_start(url: str, study_id: int, timeout_s: float = 1800) -> float:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if (latency := first_start(url, study_id)) is not None:
            return latency
        time.sleep(0.1)
    raise TimeoutError(f"study {study_id} did not start")


def completed(url: str, study_ids: list[int]) -> int:
    with session_scope(url) as session:
        return session.scalar(select(func.count(Rollout.id)).where(
            Rollout.study_id.in_(study_ids), Rollout.state.in_(("done", "failed")))) or 0


def worker_seconds(url: str, study_ids: list[int]) -> float:
    with session_scope(url) as session:
        return session.scalar(select(func.sum(Rollout.wall_s)).where(
            Rollout.study_id.in_(study_ids), Rollout.state.in_(("done", "failed")))) or 0.0


def part_latency(kind: str) -> None:
    with deployment(kind, 2) as (settings, api):
        wait_done(api, f"/studies/{api.post('/studies', WARM)['id']}")
        sweep = api.post("/sweeps", {"targets": {"random": 100, "seed": 7},
                                     "solvers": ["bo", "cmaes"], "seed": 1})
        url = settings.db_url
        time.sleep(20)  # the sweep in full swing: both workers busy, its queue long
        latencies = []
        for target in STANDALONE_TARGETS:
            study = api.post("/studies", {"scenario": "reaching", "solver": "bo",
                                          "target": target, "budget": 6, "seed": 2})
            latencies.append(wait_first_start(url, study["id"]))
            print(f"  standalone study {study['id']}: first rollout {latencies[-1]:.2f} s "
                  f"after its POST; sweep rollouts done {completed(url, sweep['study_ids'])}"
                  f" ({load()})")
            time.sleep(10)
        api.post(f"/sweeps/{sweep['id']}/cancel")
        print(f"latency: median {statistics.median(latencies):.2f} s, "
              f"max {max(latencies):.2f} s over {len(latencies)} submissions "
              f"during a 200-study sweep on 2 workers ({load()})")


def part_sweeps(kind: str, duration_s: float) -> None:
    with deployment(kind, 2) as (settings, api):
        wait_done(api, f"/studies/{api.post('/studies', WARM)['id']}")
        # Equal sweeps (the same targets and seeds): the same work, rollout for rollout, so
        # that equal worker time is equal counts of completed rollouts.
        sweeps = [api.post("/sweeps", {"targets": {"random": 20, "seed": 11},
                                       "solvers": ["bo", "cmaes"], "seed": 11})
                  for _ in range(2)]  # fmt: skip
        url, t0 = settings.db_url, time.monotonic()
        samples = []
        while (t := time.monotonic() - t0) < duration_s:
            counts = [completed(url, s["study_ids"]) for s in sweeps]
            samples.append((t, counts))
            print(f"  t = {t:5.1f} s: completed rollouts {counts[0]} / {counts[1]}")
            time.sleep(30 - (time.monotonic() - t0) % 30)
        counts = [completed(url, s["study_ids"]) for s in sweeps]
        samples.append((time.monotonic() - t0, counts))
        for s in sweeps:
            api.post(f"/sweeps/{s['id']}/cancel")
        base = next(c for t, c in samples if t >= 60)
        gained = [counts[i] - base[i] for i in range(2)]
        ratio = min(gained) / max(gained) if max(gained) else float("nan")
        seconds = [worker_seconds(url, s["study_ids"]) for s in sweeps]
        print(f"two sweeps: after the first minute {gained[0]} / {gained[1]} rollouts "
              f"completed (ratio {ratio:.3f}) over {samples[-1][0] - 60:.0f} s; simulation "
              f"time of all their rollouts {seconds[0]:.0f} / {seconds[1]:.0f} s ({load()})")


def part_walltime(kind: str, targets: int) -> None:
    with deployment(kind, 2) as (settings, api):
        wait_done(api, f"/studies/{api.post('/studies', WARM)['id']}")
        sweep = api.post("/sweeps", {"targets": {"random": targets, "seed": 7},
                                     "solvers": ["bo", "cmaes"], "seed": 1})
        wait_done(api, f"/sweeps/{sweep['id']}")
        t = study_timing(settings.db_url, sweep["study_ids"])
        print(f"sweep of {targets} random targets x (bo, cmaes): {t['rollouts']} rollouts in "
              f"{t['elapsed_s']:.1f} s (simulation {t['wall_s']:.1f} s) ({load()})")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--part", choices=["latency", "sweeps", "walltime", "all"],
                        default="all")
    parser.add_argument("--deployment", choices=["embedded", "scaleout"], default="embedded")
    parser.add_argument("--targets", type=int, default=6, help="walltime: sweep targets")
    parser.add_argument("--duration", type=float, default=180, help="sweeps: seconds")
    args = parser.parse_args()
    print(f"deployment: {args.deployment}, 2 workers ({load()})")
    if args.part in ("latency", "all"):
        part_latency(args.deployment)
    if args.part in ("sweeps", "all"):
        part_sweeps(args.deployment, args.duration)
    if args.part in ("walltime", "all"):
        part_walltime(args.deployment, args.targets)


if __name__ == "__main__":
    main()
