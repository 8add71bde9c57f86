"""Databases for the service tests: a fresh SQLite file and a fresh PostgreSQL database."""

from __future__ import annotations

import pytest

from services.store.migrate import upgrade
from services.store.scratch import scratch_database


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
