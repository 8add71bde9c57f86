"""The lease heartbeat: a thread renews a running rollout's lease while it simulates."""

from __future__ import annotations

import logging
import threading

from sqlalchemy.exc import SQLAlchemyError

from services.store.db import session_scope
from services.store.rollouts import heartbeat

log = logging.getLogger(__name__)


class Heartbeat:
    """`with Heartbeat(url, rollout_id, owner, every_s): ...` renews the lease every every_s;
    `lost` is set once the lease is no longer ours (reaped, or finished elsewhere)."""

    def __init__(self, url: str, rollout_id: int, owner: str, every_s: float):
        self.url, self.rollout_id, self.owner, self.every_s = url, rollout_id, owner, every_s
        self._stop = threading.Event()
        self.lost = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="heartbeat", daemon=True)

    def _beat(self) -> None:
        while not self._stop.wait(self.every_s):
            try:
                with session_scope(self.url, write=True) as session:
                    if not heartbeat(session, self.rollout_id, self.owner):
                        log.warning("lost the lease of rollout %s", self.rollout_id)
                        self.lost.set()
                        return
            except SQLAlchemyError:  # the database is away: the reaper may take the lease
                log.exception("heartbeat of rollout %s failed", self.rollout_id)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
