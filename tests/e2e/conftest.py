"""Fixtures of the end-to-end tests: an embedded and a scale-out deployment, a Redis of our
own to restart. The machinery lives in e2e_support."""

from __future__ import annotations

import secrets

import pytest
from e2e_support import Deployment, RedisServer

from services.store.migrate import upgrade
from services.store.scratch import scratch_database


@pytest.fixture
def embedded(tmp_path):
    deployment = Deployment(tmp_path, f"sqlite:///{tmp_path / 'tcopt.db'}", None)
    upgrade(deployment.database_url)
    yield deployment
    deployment.stop()


@pytest.fixture
def postgres_url():
    with scratch_database("e2e") as url:
        upgrade(url)
        yield url


@pytest.fixture
def scaleout(tmp_path, postgres_url):
    """PostgreSQL and the machine's Redis."""
    broker = f"redis://127.0.0.1:6379/{secrets.randbelow(14) + 1}"
    deployment = Deployment(tmp_path, postgres_url, broker, queue=f"tcopt-{secrets.token_hex(4)}")
    yield deployment
    deployment.stop()


@pytest.fixture
def own_redis(tmp_path):
    server = RedisServer(tmp_path)
    server.start()
    yield server
    server.kill()

