"""Celery configuration. Reliability settings follow the design: a task is acknowledged only after
it ran (acks_late), requeued if its process dies (reject_on_worker_lost), and each process
reserves one message at a time (prefetch 1) so that a long rollout never holds others back.
The database lease and the reaper cover what the broker cannot (see services.worker.reaper).
"""

from __future__ import annotations

from celery import Celery

from services.settings import Settings


def broker_options(settings: Settings) -> dict:
    if settings.broker.startswith("filesystem"):
        folder = settings.broker_folder
        for sub in ("queue", "control"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        return {
            "data_folder_in": str(folder / "queue"),
            "data_folder_out": str(folder / "queue"),
            "control_folder": str(folder / "control"),
            # The filesystem transport polls: keep the wait short against rollouts of ~1 s.
            "polling_interval": 0.02,
        }
    # Redis: an unacknowledged message of a dead worker comes back after this long; the
    # reaper usually re-queues the rollout sooner, and duplicates are harmless.
    return {"visibility_timeout": 600}


FILESYSTEM_TRANSPORT = "services.worker.fs_transport:Transport"
"""The filesystem broker, with puts a consumer can never see half-written."""


def make_celery(settings: Settings) -> Celery:
    app = Celery("tcopt", broker=settings.broker, include=["services.worker.tasks"])
    if settings.broker.startswith("filesystem"):
        app.conf.broker_transport = FILESYSTEM_TRANSPORT
    app.conf.update(
        broker_transport_options=broker_options(settings),
        broker_connection_retry_on_startup=True,
        task_default_queue=settings.queue,
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        task_ignore_result=True,
        worker_prefetch_multiplier=1,
        worker_concurrency=settings.worker_concurrency,
        worker_hijack_root_logger=False,
        # A publish while the broker is down must not hang a request or a worker: the
        # rows are committed as queued and the reaper enqueues them later.
        task_publish_retry_policy={"max_retries": 2, "interval_start": 0.2, "interval_step": 0.5},
    )
    return app
