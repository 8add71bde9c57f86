"""The headless browser of the dashboard tests: Debian's Chromium, which `make test` installs
(`make system-deps`). Missing, it is an error of the set-up, not a reason to skip."""

from __future__ import annotations

import os

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--headless", "--enable-unsafe-swiftshader", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]  # fmt: skip


def chromium() -> str:
    """Chromium's path; fails the test, with the remedy, where it is not installed."""
    assert os.path.exists(CHROMIUM), f"{CHROMIUM} is missing: run `make system-deps`"
    return CHROMIUM
