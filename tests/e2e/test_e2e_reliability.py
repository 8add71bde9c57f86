"""Reliability with real processes: a worker SIGKILLed mid-rollout, a broker restart.

Either way every study must finish with exactly its evaluations: none lost, none counted
twice (checked against Algorithm 1 rebuilt from the stored rows).
"""

from __future__ import annotations

import os
import time

from e2e_support import Deployment, assert_exact_evaluations, wait_finished, wait_for
from sqlalchemy import select

from services.store.db import session_scope
from services.store.models import Rollout

STUDY = {"scenario": "reaching", "solver": "cmaes", "target": [0.36, -0.23, 0.5],
         "budget": 8, "seed": 2}  # fmt: skip


def running_owners(url: str, study_id: int) -> dict[int, str]:
    with session_scope(url) as session:
        rows = session.execute(select(Rollout.id, Rollout.lease_owner).where(
            Rollout.study_id == study_id, Rollout.state == "running"))  # fmt: skip
        return dict(rows.all())


def _pool_pids(worker) -> set[int]:
    """The worker's main process and its pool children (they share its session)."""
    pids = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if os.getsid(int(entry)) == worker.pid:
                    pids.add(int(entry))
            except OSError:
                continue
    return pids


def test_worker_sigkill_mid_rollout(embedded: Deployment):
    workers = [embedded.start_worker() for _ in range(2)]
    with embedded.api() as api:
        study_id = api.post("/studies", json=STUDY).json()["id"]
        url = embedded.database_url
        # Wait for a generation rollout (index > 0) running, then kill the worker that has it.
        owners = wait_for(
            lambda: o if len(o := running_owners(url, study_id)) == 2 else None,
            180,
            "two rollouts running",
        )
        victim_rollout, owner = next(iter(owners.items()))
        pid = int(owner.rsplit(":", 1)[1])
        victim = next(w for w in workers if pid in _pool_pids(w))
        embedded.kill(victim)
        study = wait_finished(api, study_id, 300)
    rollouts = assert_exact_evaluations(url, study_id)
    killed = next(r for r in rollouts if r.id == victim_rollout)
    assert killed.attempts == 2 and killed.state == "done"
    assert study["progress"]["evaluations"] == len(rollouts)


def test_broker_restart(postgres_url, own_redis, tmp_path):
    deployment = Deployment(tmp_path, postgres_url, own_redis.url)
    try:
        for _ in range(2):
            deployment.start_worker()
        with deployment.api() as api:
            study_id = api.post("/studies", json=STUDY).json()["id"]
            wait_for(lambda: api.get(f"/studies/{study_id}").json()["progress"]["queued"] >= 3,
                     180, "a generation waiting in the broker")  # fmt: skip
            own_redis.kill()  # no persistence: every queued message is gone
            time.sleep(2)
            own_redis.start()
            study = wait_finished(api, study_id, 300)
        rollouts = assert_exact_evaluations(postgres_url, study_id)
        assert study["progress"]["evaluations"] == len(rollouts)
    finally:
        deployment.stop()
