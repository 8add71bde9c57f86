"""Engines and sessions for one database URL, on SQLite (embedded) or PostgreSQL (scale-out).

SQLite runs in WAL mode so that readers (API, dashboard) never block the writer, and write
transactions start with BEGIN IMMEDIATE: they take the write lock up front, which serialises
study advancement the way SELECT ... FOR UPDATE does on PostgreSQL, and avoids the
read-then-upgrade deadlock of deferred transactions.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

_engines: dict[tuple[str, int], Engine] = {}


def is_sqlite(url: str) -> bool:
    return make_url(url).get_backend_name() == "sqlite"


def _sqlite_engine(url: str) -> Engine:
    database = make_url(url).database
    if database and database != ":memory:":
        Path(database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url, connect_args={"timeout": 60})

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection, _record):
        dbapi_connection.isolation_level = None  # we emit BEGIN ourselves
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection):
        immediate = connection.get_execution_options().get("write", False)
        connection.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


POOL_SIZE, POOL_OVERFLOW = 10, 40
"""At least as many connections as FastAPI's 40 worker threads: with fewer, requests holding
threads wait for connections that only the threads' session clean-up would return, and the
API deadlocks under load (50 concurrent clients did; fastapi/fastapi#3205)."""


def get_engine(url: str) -> Engine:
    """One engine per URL and process (a forked worker child must not reuse its parent's)."""
    key = (url, os.getpid())
    if key not in _engines:
        if is_sqlite(url):
            _engines[key] = _sqlite_engine(url)
        else:
            _engines[key] = create_engine(url, pool_pre_ping=True, pool_size=POOL_SIZE,
                                          max_overflow=POOL_OVERFLOW)
    return _engines[key]


def new_session(url: str, *, write: bool = False) -> Session:
    """A session on `url`; `write=True` marks one that will write (BEGIN IMMEDIATE on SQLite)."""
    engine = get_engine(url)
    bind = engine.execution_options(write=True) if write else engine
    return Session(bind=bind, expire_on_commit=False)


@contextmanager
def session_scope(url: str, *, write: bool = False) -> Iterator[Session]:
    """A session in one transaction, committed on success and rolled back on error."""
    with new_session(url, write=write) as session, session.begin():
        yield session


def dispose(url: str) -> None:
    """Close this process's pooled connections to `url` (before dropping a database)."""
    engine = _engines.pop((url, os.getpid()), None)
    if engine is not None:
        engine.dispose()
