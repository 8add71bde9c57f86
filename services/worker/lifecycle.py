"""Worker start-up and shut-down: migrate the database, run the reaper thread."""

from __future__ import annotations

from celery import signals

from services.settings import get_settings
from services.store.migrate import upgrade
from services.worker.dispatch import Dispatcher

_reapers: list = []


@signals.worker_init.connect
def _migrate(sender=None, **_kwargs) -> None:
    upgrade(get_settings().db_url)


@signals.worker_ready.connect
def _start_reaper(sender=None, **_kwargs) -> None:
    # Imported here: the reaper pulls in core (scenarios, solvers), which only workers need.
    from services.worker.reaper import ReaperThread

    reaper = ReaperThread(get_settings(), Dispatcher(sender.app))
    reaper.start()
    _reapers.append(reaper)


@signals.worker_shutdown.connect
def _stop_reaper(**_kwargs) -> None:
    for reaper in _reapers:
        reaper.stopped.set()
