"""`python -m services.dashboard [--host H] [--port P] [--database-url URL]`.

Binds 127.0.0.1:8080 by default (TCOPT_DASHBOARD_HOST / TCOPT_DASHBOARD_PORT); the
database is DATABASE_URL, else the embedded SQLite of the data folder (services.settings).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import signal
import threading

from services.dashboard.app import POLL_S, Dashboard
from services.settings import get_settings


def main(argv: list[str] | None = None) -> None:
    settings = get_settings()
    parser = argparse.ArgumentParser(prog="python -m services.dashboard")
    parser.add_argument("--host", default=settings.dashboard_host)
    parser.add_argument("--port", type=int, default=settings.dashboard_port)
    parser.add_argument("--database-url", default=settings.db_url)
    parser.add_argument("--poll", type=float, default=POLL_S, help="seconds between reads")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("websockets").setLevel(logging.WARNING)  # "server listening", "closed"
    with contextlib.redirect_stdout(io.StringIO()):  # viser's address panel: ours is below
        dashboard = Dashboard(args.database_url, args.host, args.port, args.poll)
    dashboard.start()
    print(f"tcopt dashboard on http://{args.host}:{dashboard.port} (no login: keep it local)",
          flush=True)  # fmt: skip
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    stop.wait()
    with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
        dashboard.stop()


if __name__ == "__main__":
    main()
