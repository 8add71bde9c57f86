"""The Celery app of the workers: `celery -A services.worker.app worker`."""

from __future__ import annotations

from services.settings import get_settings
from services.worker import lifecycle  # noqa: F401  (connects the start-up signals)
from services.worker.config import make_celery

app = make_celery(get_settings())
