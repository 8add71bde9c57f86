"""Shared by the service benchmarks: a stack on a fresh deployment, and timing helpers."""

from __future__ import annotations

import socket
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from services.cli.http import Api
from services.cli.up import Stack
from services.settings import Settings
from services.store.db import session_scope
from services.store.models import Study
from services.store.scratch import scratch_database

TOKEN = "bench-token"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def deployment(kind: str, workers: int):
    """(settings, api) of a running stack: `embedded` (SQLite + filesystem broker) or
    `scaleout` (a scratch PostgreSQL database + the machine's Redis, database 15)."""
    with tempfile.TemporaryDirectory(prefix="tcopt-bench-") as tmp:
        settings = Settings(data_dir=Path(tmp), api_token=TOKEN, api_port=free_port())
        if kind == "embedded":
            with _running(settings, workers) as api:
                yield settings, api
            return
        with scratch_database("bench") as url:
            settings = settings.model_copy(update={
                "database_url": url, "broker_url": "redis://127.0.0.1:6379/15",
                "queue": f"bench-{Path(tmp).name}"})  # fmt: skip
            with _running(settings, workers) as api:
                yield settings, api


@contextmanager
def _running(settings: Settings, workers: int):
    with Stack(settings, workers=workers, dashboard=False) as stack:
        stack.start(TOKEN)
        stack.wait_for_api()
        yield Api(stack.api_url, TOKEN, timeout=120)


def wait_done(api: Api, path: str, timeout_s: float = 3600) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        item = api.get(path)
        if item["state"] in ("done", "failed", "cancelled"):
            return item
        time.sleep(0.2)
    raise TimeoutError(path)


def study_timing(url: str, study_ids: list[int]) -> dict:
    """Elapsed time from the first study's creation to the last one's end, rollouts run
    and their summed simulation time, from the database's own timestamps."""
    with session_scope(url) as session:
        studies = [session.get(Study, i) for i in study_ids]
        rollouts = [r for s in studies for r in s.rollouts if r.state in ("done", "failed")]
        start = min(s.created_at for s in studies)
        end = max(s.finished_at for s in studies)
        return {
            "elapsed_s": (end - start).total_seconds(),
            "rollouts": len(rollouts),
            "wall_s": sum(r.wall_s or 0.0 for r in rollouts),
        }

