"""What a named token costs a request: scrypt alone, and GET /health vs GET /studies/1 with
the admin token, a named token (verified once, then cached) and a named token whose every
request runs scrypt (cache emptied before each), in-process (TestClient) on a scratch
PostgreSQL database, or SQLite with --sqlite.

Run: .venv/bin/python bench/token_auth.py [--n 30] [--sqlite]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import tempfile
import time
from contextlib import contextmanager

from fastapi.testclient import TestClient

from services.api.app import create_app
from services.api.auth import BearerAuth
from services.settings import Settings
from services.store.db import session_scope
from services.store.migrate import upgrade
from services.store.scratch import scratch_database
from services.store.tokens import SCRYPT_MAXMEM, SCRYPT_N, SCRYPT_P, SCRYPT_R, create_token

ADMIN = "bench-admin-token"


@contextmanager
def database(sqlite: bool):
    if sqlite:
        with tempfile.TemporaryDirectory() as folder:
            yield f"sqlite:///{os.path.join(folder, 'tcopt.db')}"
    else:
        with scratch_database("tokbench") as url:
            yield url


def _auth(app) -> BearerAuth:
    app.middleware_stack = app.middleware_stack or app.build_middleware_stack()
    layer = app.middleware_stack
    while not isinstance(layer, BearerAuth):
        layer = layer.app
    return layer


def timed(client: TestClient, path: str, token: str, n: int, before=None) -> float:
    times = []
    for _ in range(n):
        if before:
            before()
        started = time.perf_counter()
        response = client.get(path, headers={"Authorization": f"Bearer {token}"})
        times.append(time.perf_counter() - started)
        assert response.status_code in (200, 404), response.text
    return statistics.median(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=30)
    parser.add_argument("--sqlite", action="store_true")
    args = parser.parse_args()

    salt = os.urandom(16)
    started = time.perf_counter()
    for _ in range(args.n):
        hashlib.scrypt(b"x" * 43, salt=salt, n=SCRYPT_N, r=SCRYPT_R, p=SCRYPT_P,
                       maxmem=SCRYPT_MAXMEM, dklen=32)  # fmt: skip
    print(f"scrypt n={SCRYPT_N} r={SCRYPT_R} p={SCRYPT_P}: "
          f"{(time.perf_counter() - started) / args.n * 1e3:.0f} ms")

    with database(args.sqlite) as url, tempfile.TemporaryDirectory() as data:
        upgrade(url)
        with session_scope(url, write=True) as session:
            named = create_token(session, "bench")
        app = create_app(Settings(data_dir=data, database_url=url, api_token=ADMIN))
        with TestClient(app) as client:
            auth = _auth(app)
            for path in ("/health", "/studies/1"):
                admin = timed(client, path, ADMIN, args.n)
                cached = timed(client, path, named, args.n)
                fresh = timed(client, path, named, args.n, before=auth.cache._entries.clear)
                print(f"GET {path:12} median ms: admin {admin:.1f}, named (cached) {cached:.1f}, "
                      f"named (scrypt every request) {fresh:.1f}")


if __name__ == "__main__":
    main()
