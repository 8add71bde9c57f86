"""Databases for the service tests: a fresh SQLite file and a fresh PostgreSQL database."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from services.api.app import create_app
from services.settings import Settings
from services.store.db import session_scope
from services.store.migrate import upgrade
from services.store.models import Rollout, Study
from services.store.replay import encode
from services.store.rollouts import RolloutResult, add_candidates, record
from services.store.scratch import scratch_database

TOKEN = "test-token"


@pytest.fixture
def sqlite_url(tmp_path):
    return f"sqlite:///{tmp_path / 'tcopt.db'}"


@pytest.fixture
def pg_url():
    with scratch_database("test") as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request, tmp_path):
    """A migrated, empty database on each backend the product supports."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'tcopt.db'}"
        upgrade(url)
        yield url
    else:
        with scratch_database("test") as url:
            upgrade(url)
            yield url


def _client(url: str, data_dir):
    settings = Settings(data_dir=data_dir, database_url=url, api_token=TOKEN)
    client = TestClient(create_app(settings), headers={"Authorization": f"Bearer {TOKEN}"})
    client.app_settings = settings
    return client


@pytest.fixture
def api(db_url, tmp_path):
    """The API on a fresh database of each backend, with a filesystem broker and no worker."""
    with _client(db_url, tmp_path / "data") as client:
        yield client


@pytest.fixture
def lite_api(sqlite_url, tmp_path):
    """The API on SQLite only, for behaviour that does not depend on the database."""
    upgrade(sqlite_url)
    with _client(sqlite_url, tmp_path / "data") as client:
        yield client


def add_finished_rollouts(url: str, study_id: int, n: int = 3) -> list[int]:
    """Store n done rollouts (costs, summary, replay) as a worker would, for read tests."""
    with session_scope(url, write=True) as session:
        study = session.get(Study, study_id)
        ids = add_candidates(session, study, [(i, [0.01 * i, -0.1, 0.5]) for i in range(n)])
        for i, rollout_id in enumerate(ids):
            rollout = session.get(Rollout, rollout_id)
            replay = encode({"t": np.linspace(0, 1, 50), "com": np.zeros((50, 3)), "frames": ["a"]})
            result = RolloutResult(
                failed=False,
                cost={
                    "tracking": {"com": 0.1, "hand": 0.2},
                    "goal": {"com": 0.3, "hand": 0.4},
                    "energy": 0.5,
                    "t_end": 2.0,
                    "j_c": 1.0 - 0.1 * i,
                },
                attained=i > 0,
                wall_s=0.7,
                summary={"attained": i > 0},
                replay=replay,
            )
            relative = {"total": 1.0 - 0.1 * i, "tracking": 1.0, "goal": 1.0, "energy": 1.0}
            record(session, rollout, result, relative)
        study.best_index = n - 1
    return ids
