"""Sending work to the broker. Rows are committed before their messages are sent, so a
message lost here (broker down) only delays the work: the reaper enqueues it again."""

from __future__ import annotations

import logging

from celery import Celery
from kombu.exceptions import KombuError

RUN_ROLLOUT = "tcopt.run_rollout"
ADVANCE_STUDY = "tcopt.advance_study"

log = logging.getLogger(__name__)


class Dispatcher:
    """Publishes rollout and study-advancement tasks by name (no import of the tasks)."""

    def __init__(self, celery: Celery):
        self.celery = celery

    def _send(self, name: str, ids: list[int]) -> bool:
        if not ids:
            return True
        try:
            with self.celery.producer_or_acquire() as producer:
                for item in ids:
                    self.celery.send_task(name, args=[item], producer=producer)
        except (KombuError, OSError) as exc:
            log.warning(
                "broker unavailable, %d %s task(s) left to the reaper: %s", len(ids), name, exc
            )
            return False
        return True

    def rollouts(self, ids: list[int]) -> bool:
        return self._send(RUN_ROLLOUT, ids)

    def studies(self, ids: list[int]) -> bool:
        return self._send(ADVANCE_STUDY, ids)

    def queue_size(self) -> int:
        """Messages waiting in the broker (not those reserved by workers)."""
        with self.celery.connection_for_read() as connection:
            queue = self.celery.conf.task_default_queue
            return connection.default_channel.queue_declare(queue=queue).message_count
