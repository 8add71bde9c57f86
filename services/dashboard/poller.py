"""A daemon thread that calls `tick()` every `interval_s` seconds until stopped."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

log = logging.getLogger(__name__)


class Poller:
    def __init__(self, tick: Callable[[], None], interval_s: float):
        self.tick = tick
        self.interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="dashboard-poller")

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)

    def _run(self) -> None:
        while True:
            try:
                self.tick()
            except Exception:  # keep polling: the database may come back
                log.exception("dashboard poll failed")
            if self._stop.wait(self.interval_s):
                return
