"""The Celery app of the workers: `celery -A services.worker.app worker`."""

from __future__ import annotations

import warnings

from celery.exceptions import SecurityWarning

from services.settings import get_settings
from services.worker import lifecycle  # noqa: F401  (connects the start-up signals)
from services.worker.config import make_celery

# Celery warns at every start as root (containers, CI machines): the danger it means is
# unpickling messages, and the workers accept JSON alone (Celery's default accept_content).
warnings.filterwarnings("ignore", "You're running the worker with superuser", SecurityWarning)

app = make_celery(get_settings())
