"""Alembic environment: the URL comes from services.settings unless the caller passes a
connection (services.store.migrate does, holding a lock so parallel start-ups migrate once)."""

from __future__ import annotations

from alembic import context
from sqlalchemy import create_engine, pool

from services.settings import get_settings
from services.store.models import Base

config = context.config
target_metadata = Base.metadata


def _configure(**kwargs) -> None:
    context.configure(
        target_metadata=target_metadata,
        render_as_batch=True,  # SQLite needs table rebuilds for ALTER
        compare_type=True,
        **kwargs,
    )


def run_offline() -> None:
    _configure(url=get_settings().db_url, literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection=connection)
        with context.begin_transaction():
            context.run_migrations()
        return
    engine = create_engine(get_settings().db_url, poolclass=pool.NullPool)
    with engine.connect() as connection:
        _configure(connection=connection)
        with context.begin_transaction():
            context.run_migrations()


if context.is_offline_mode():
    run_offline()
else:
    run_online()
