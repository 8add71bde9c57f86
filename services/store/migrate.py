"""`alembic upgrade head`, run by every start-up path (API, worker, `tcopt up`).

Several processes may start at once (`--scale worker=N`), so the upgrade runs under a lock:
a PostgreSQL advisory lock, or an exclusive file lock beside the SQLite database.
"""

from __future__ import annotations

import fcntl
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import text
from sqlalchemy.engine import make_url

from services.store.db import get_engine, is_sqlite

MIGRATIONS = Path(__file__).resolve().with_name("migrations")
"""Inside the package, so that an installed tcopt migrates its database (alembic.ini, at the
repository's root, points the `alembic` command of a checkout here)."""
_ADVISORY_KEY = 0x7C0F7  # any constant shared by all tcopt processes


def alembic_config() -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    return config


def _upgrade_on(connection) -> None:
    config = alembic_config()
    config.attributes["connection"] = connection
    command.upgrade(config, "head")


def upgrade(url: str) -> None:
    """Bring the database at `url` to the newest schema; safe to call concurrently."""
    engine = get_engine(url)
    if is_sqlite(url):
        database = make_url(url).database or ""
        lock_path = Path(database + ".migrate.lock")
        lock_path.parent.mkdir(parents=True, exist_ok=True)
        with open(lock_path, "w") as lock, engine.connect() as connection:
            fcntl.flock(lock, fcntl.LOCK_EX)
            _upgrade_on(connection)
            connection.commit()
        return
    with engine.connect() as connection:
        connection.execute(text("SELECT pg_advisory_lock(:k)"), {"k": _ADVISORY_KEY})
        connection.commit()
        try:
            _upgrade_on(connection)
            connection.commit()
        finally:
            connection.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": _ADVISORY_KEY})
            connection.commit()


if __name__ == "__main__":  # `python -m services.store.migrate`: the compose migration step
    from services.settings import get_settings

    upgrade(get_settings().db_url)
