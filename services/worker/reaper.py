"""The reaper: recovers work the broker or a dead worker lost, from the database alone.

- A running rollout whose heartbeat is older than the lease timeout lost its worker: it is
  queued again, or after `max_attempts` marked failed with the reason (the study then
  advances with that failure, like any other).
- Queued rollouts, and active studies with nothing pending, that have waited long while the
  broker queue is empty lost their message (a broker restart): they are enqueued again.
  Duplicates are harmless: claims and advancement are conditional.

Every worker runs one in a thread; they may race, each step being a conditional update.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from datetime import timedelta

from kombu.exceptions import KombuError
from sqlalchemy import exists, select
from sqlalchemy.exc import SQLAlchemyError

from services.settings import Settings
from services.store.db import session_scope
from services.store.models import ROLLOUT_PENDING, STUDY_ACTIVE, Rollout, Study
from services.store.rollouts import (
    expire,
    lost_queued,
    mark_enqueued,
    stale_cutoff,
    stale_running,
)
from services.store.studies import lock_study
from services.store.types import utcnow
from services.worker.advance import advance
from services.worker.dispatch import Dispatcher

log = logging.getLogger(__name__)


@dataclass
class Reaped:
    requeued: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    resent: list[int] = field(default_factory=list)
    restarted: list[int] = field(default_factory=list)


def _stalled_studies(session, older_than_s: float) -> list[int]:
    """Active studies with no pending rollout, untouched for a while: their message is lost."""
    cutoff = utcnow() - timedelta(seconds=older_than_s)
    pending = exists().where(Rollout.study_id == Study.id, Rollout.state.in_(ROLLOUT_PENDING))
    return list(
        session.scalars(
            select(Study.id).where(
                Study.state.in_(STUDY_ACTIVE), Study.updated_at < cutoff, ~pending
            )
        )
    )


def _verdict(rollout: Rollout, study: Study, max_attempts: int) -> tuple[str, str]:
    lost = f"lease of {rollout.lease_owner} expired on attempt {rollout.attempts}"
    if study.state not in STUDY_ACTIVE:
        return "cancelled", f"{lost}; study {study.state}"
    if rollout.attempts < max_attempts:
        return "queued", lost
    return "failed", f"worker lost on each of {rollout.attempts} attempts ({lost})"


def reap_leases(settings: Settings, dispatcher: Dispatcher, report: Reaped) -> None:
    url = settings.db_url
    cutoff = stale_cutoff(settings.lease_timeout_s)
    with session_scope(url) as session:  # the usual case, found without the write lock
        if not stale_running(session, cutoff):
            return
    failed_studies: set[int] = set()
    with session_scope(url, write=True) as session:
        for rollout in stale_running(session, cutoff):
            study = lock_study(session, rollout.study_id)  # lock order: study, then rollouts
            state, error = _verdict(rollout, study, settings.max_attempts)
            if not expire(session, rollout, cutoff, state, error):
                continue
            if state == "queued":
                report.requeued.append(rollout.id)
            elif state == "failed":
                report.failed.append(rollout.id)
                failed_studies.add(study.id)
    dispatcher.rollouts(report.requeued)
    for study_id in failed_studies:  # the failure may complete a batch
        with session_scope(url, write=True) as session:
            study = lock_study(session, study_id)
            new_ids = advance(session, study, settings.max_failures)
        dispatcher.rollouts(new_ids)


def resend_lost(settings: Settings, dispatcher: Dispatcher, report: Reaped) -> None:
    if dispatcher.queue_size() > 0:
        return
    with session_scope(settings.db_url) as session:
        report.resent = lost_queued(session, settings.requeue_after_s)
        report.restarted = _stalled_studies(session, settings.requeue_after_s)
    if report.resent:
        with session_scope(settings.db_url, write=True) as session:
            mark_enqueued(session, report.resent)
    dispatcher.rollouts(report.resent)
    dispatcher.studies(report.restarted)


def reap(settings: Settings, dispatcher: Dispatcher) -> Reaped:
    report = Reaped()
    reap_leases(settings, dispatcher, report)
    resend_lost(settings, dispatcher, report)
    if report.requeued or report.failed or report.resent or report.restarted:
        log.warning("reaper: %s", report)
    return report


class ReaperThread(threading.Thread):
    """Runs :func:`reap` every `reaper_interval_s` until stopped."""

    def __init__(self, settings: Settings, dispatcher: Dispatcher):
        super().__init__(name="tcopt-reaper", daemon=True)
        self.settings, self.dispatcher = settings, dispatcher
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.settings.reaper_interval_s):
            try:
                reap(self.settings, self.dispatcher)
            except (SQLAlchemyError, KombuError, OSError):  # retried at the next interval
                log.exception("reaper pass failed")
