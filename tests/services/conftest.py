"""Databases for the service tests: a fresh SQLite file and a fresh PostgreSQL database."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from service_support import TOKEN

from services.api.app import create_app
from services.settings import Settings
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
