"""`python -m services.api [--host H] [--port P]`: migrate the database, then serve."""

from __future__ import annotations

import argparse

import uvicorn

from services.api.app import create_app
from services.settings import get_settings
from services.store.migrate import upgrade


def main(argv: list[str] | None = None) -> None:
    settings = get_settings()
    parser = argparse.ArgumentParser(prog="python -m services.api")
    parser.add_argument("--host", default=settings.api_host)
    parser.add_argument("--port", type=int, default=settings.api_port)
    args = parser.parse_args(argv)
    upgrade(settings.db_url)
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="warning")


if __name__ == "__main__":
    main()
