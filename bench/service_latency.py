"""GET /studies and GET /sweeps/{id} latency with 200 studies and 10,000 rollouts stored,
on PostgreSQL (goal: p99 under 100 ms).

Synthetic rows are inserted directly (one sweep of 100 targets x 2 solvers, 50 finished
rollouts each, with costs and summaries but no replay data); then a real API process is
queried over HTTP, one request at a time.

Run: .venv/bin/python bench/service_latency.py [--requests 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from service_common import TOKEN, free_port

from services.cli.http import Api
from services.cli.up import Stack
from services.settings import Settings
from services.store.db import session_scope
from services.store.migrate import upgrade
from services.store.models import Rollout, Study, Sweep
from services.store.scratch import scratch_database
from services.store.types import utcnow

STUDIES, ROLLOUTS = 200, 50


def populate(url: str) -> int:
    rng = np.random.default_rng(0)
    now = utcnow()
    with session_scope(url, write=True) as session:
        sweep = Sweep(name="latency", scenario="reaching", solvers=["bo", "cmaes"],
                      targets={"kind": "random", "n": 100, "seed": 0})  # fmt: skip
        session.add(sweep)
        session.flush()
        studies = []
        for i in range(STUDIES):
            target = rng.uniform([-0.1, -0.4, 0.0], [0.6, 0.2, 1.0]).tolist()
            studies.append(Study(
                sweep_id=sweep.id, name=f"study {i}", scenario="reaching",
                params={"target": target}, solver=("bo", "cmaes")[i % 2], solver_options={},
                seed=0, budget=ROLLOUTS, lower=[-0.02, -0.16, 0.38], upper=[0.06, 0.02, 0.52],
                theta0=[0.015, -0.11, 0.51], state="done", reason="converged",
                best_index=int(rng.integers(ROLLOUTS)), case="reachable", finished_at=now,
            ))  # fmt: skip
        session.add_all(studies)
        session.flush()
        rows = []
        for study in studies:
            for index in range(ROLLOUTS):
                j_c = float(rng.uniform(5, 20))
                rows.append({
                    "study_id": study.id, "index": index, "generation": index,
                    "theta": rng.uniform(study.lower, study.upper).tolist(), "state": "done",
                    "attempts": 1, "tracking": {"com": j_c / 4, "r_hand": j_c / 4},
                    "goal": {"com": j_c / 4, "r_hand": j_c / 8}, "energy": j_c / 8,
                    "t_end": 5.0, "j_c": j_c, "rel_total": j_c / 10, "rel_tracking": 1.0,
                    "rel_goal": 1.0, "rel_energy": 1.0, "attained": bool(index % 2),
                    "wall_s": 0.7, "summary": {"attained": bool(index % 2), "t_end": 5.0},
                    "enqueued_at": now, "started_at": now, "finished_at": now,
                })  # fmt: skip
        session.execute(Rollout.__table__.insert(), rows)
        return sweep.id


def measure(api: Api, path: str, params: dict, n: int) -> np.ndarray:
    api.get(path, **params)  # warm
    times = []
    for _ in range(n):
        started = time.perf_counter()
        api.get(path, **params)
        times.append(time.perf_counter() - started)
    return 1000 * np.array(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--requests", type=int, default=300)
    args = parser.parse_args()
    with scratch_database("latency") as url:
        upgrade(url)
        sweep_id = populate(url)
        settings = Settings(database_url=url, api_token=TOKEN, api_port=free_port())
        with Stack(settings, workers=0, dashboard=False) as stack:
            stack.start(TOKEN)
            stack.wait_for_api()
            api = Api(stack.api_url, TOKEN)
            print(f"PostgreSQL, {STUDIES} studies, {STUDIES * ROLLOUTS} rollouts, "
                  f"{args.requests} sequential requests each")  # fmt: skip
            for path, params in [("/studies", {}), ("/studies", {"sweep_id": sweep_id}),
                                 ("/studies", {"limit": 200}), (f"/sweeps/{sweep_id}", {})]:
                ms = measure(api, path, params, args.requests)
                label = path + ("?" + "&".join(f"{k}={v}" for k, v in params.items())
                                if params else "")  # fmt: skip
                print(f"GET {label:32} p50 {np.percentile(ms, 50):6.1f} ms  "
                      f"p99 {np.percentile(ms, 99):6.1f} ms  max {ms.max():6.1f} ms")


if __name__ == "__main__":
    main()
