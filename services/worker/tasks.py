"""The Celery tasks: both take an id, and both mean "a worker slot is free"; the rows and the
scheduling rule (services.worker.schedule) say what runs."""

from __future__ import annotations

from functools import cache

from services.settings import get_settings
from services.worker.app import app
from services.worker.dispatch import ADVANCE_STUDY, RUN_ROLLOUT, Dispatcher
from services.worker.execute import Executor


@cache
def executor() -> Executor:
    return Executor(get_settings(), Dispatcher(app))


@app.task(name=RUN_ROLLOUT)
def run_rollout(rollout_id: int) -> None:
    executor().run(rollout_id)


@app.task(name=ADVANCE_STUDY)
def advance_study(study_id: int) -> None:
    executor().advance_or_run(study_id)
