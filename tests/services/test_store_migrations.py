"""The migrations build the schema the models describe, on both backends."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect

from services.store.db import get_engine
from services.store.migrate import upgrade
from services.store.models import Base


@pytest.mark.parametrize("backend", ["sqlite_url", "pg_url"])
def test_upgrade_from_empty_matches_models(backend, request):
    url = request.getfixturevalue(backend)
    upgrade(url)
    upgrade(url)  # a second start-up finds head and does nothing
    with get_engine(url).connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        assert compare_metadata(context, Base.metadata) == []
        assert context.get_current_revision() is not None
        tables = set(inspect(connection).get_table_names())
    assert {"sweeps", "studies", "rollouts", "replays", "alembic_version"} <= tables


def test_sqlite_runs_in_wal_mode(sqlite_url):
    upgrade(sqlite_url)
    with get_engine(sqlite_url).connect() as connection:
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"


def test_parallel_start_ups_migrate_once(pg_url, tmp_path):
    """Workers scaled to N start at once: each runs the upgrade, the advisory lock makes it
    safe (on SQLite, `tcopt up` migrates before it starts any child)."""
    url = pg_url
    env = os.environ | {"DATABASE_URL": url, "TCOPT_DATA_DIR": str(tmp_path)}
    processes = [
        subprocess.Popen([sys.executable, "-m", "services.store.migrate"], env=env,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
        for _ in range(3)
    ]
    for process in processes:
        _, err = process.communicate(timeout=120)
        assert process.returncode == 0, err
    with get_engine(url).connect() as connection:
        context = MigrationContext.configure(connection)
        assert context.get_current_revision() is not None
        assert compare_metadata(context, Base.metadata) == []


def test_reading_commands_upgrade_an_older_database(sqlite_url, tmp_path):
    """`tcopt report` on a database left by an older tcopt (here at revision 0002, before
    owners) brings it to the newest schema instead of failing on a missing column."""
    from alembic import command

    from services.cli import deployment_db
    from services.store.migrate import alembic_config

    config = alembic_config()
    with get_engine(sqlite_url).begin() as connection:
        config.attributes["connection"] = connection
        command.upgrade(config, "0002")
    columns = inspect(get_engine(sqlite_url)).get_columns("studies")
    assert "owner" not in {column["name"] for column in columns}
    assert deployment_db(argparse.Namespace(db=sqlite_url)) == sqlite_url
    with get_engine(sqlite_url).connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        assert compare_metadata(context, Base.metadata) == []
