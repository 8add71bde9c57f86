"""Service settings, read from the environment so that both deployments share one code path.

The embedded default (no variable set) is SQLite in WAL mode and Celery's filesystem broker,
both under the data folder; the scale-out deployment only sets DATABASE_URL and BROKER_URL.
"""

from __future__ import annotations

import secrets
from functools import lru_cache
from pathlib import Path

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

TOKEN_FILE = "api_token"


class Settings(BaseSettings):
    """Everything the API, the workers and `tcopt up` need to find each other."""

    model_config = SettingsConfigDict(env_prefix="TCOPT_", extra="ignore")

    data_dir: Path = Field(default=Path(".tcopt"), description="Embedded data folder.")
    database_url: str | None = Field(
        default=None, validation_alias=AliasChoices("DATABASE_URL", "TCOPT_DATABASE_URL")
    )
    broker_url: str | None = Field(
        default=None, validation_alias=AliasChoices("BROKER_URL", "TCOPT_BROKER_URL")
    )
    api_token: str | None = None
    api_host: str = "127.0.0.1"
    api_port: int = 8000
    dashboard_host: str = "127.0.0.1"
    dashboard_port: int = 8080
    worker_concurrency: int = Field(default=1, ge=1)
    queue: str = Field(default="tcopt", description="Broker queue of the tasks.")
    # Lease: a running rollout whose heartbeat is older than lease_timeout_s is re-queued.
    heartbeat_s: float = Field(default=5.0, gt=0)
    lease_timeout_s: float = Field(default=30.0, gt=0)
    reaper_interval_s: float = Field(default=10.0, gt=0)
    max_attempts: int = Field(default=3, ge=1)
    # A study whose last max_failures rollouts all failed ends failed.
    max_failures: int = Field(default=10, ge=1)
    # Queued rows older than this while the broker queue is empty lost their message.
    requeue_after_s: float = Field(default=30.0, gt=0)
    # Fair share (services.worker.schedule): worker-seconds are counted over the last
    # fair_window_s, in whole fair_quantum_s (consumers within one quantum tie: locality).
    fair_window_s: float = Field(default=120.0, gt=0)
    fair_quantum_s: float = Field(default=5.0, ge=0)

    @property
    def db_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'tcopt.db').resolve()}"

    @property
    def broker(self) -> str:
        # The host means nothing to the filesystem transport, but without one kombu warns
        # ("No hostname was supplied") on every connection: once per task in a worker's log.
        return self.broker_url or "filesystem://localhost"

    @property
    def broker_folder(self) -> Path:
        """Message folder of the filesystem broker (embedded default only)."""
        return (self.data_dir / "broker").resolve()

    @property
    def token_file(self) -> Path:
        return (self.data_dir / TOKEN_FILE).resolve()

    def read_token(self) -> str | None:
        """The API token: the environment first, else the data folder's token file."""
        if self.api_token:
            return self.api_token
        if self.token_file.is_file():
            return self.token_file.read_text().strip() or None
        return None

    def ensure_token(self) -> tuple[str, Path | None]:
        """Return (token, file it was written to or read from; None when from the environment)."""
        if self.api_token:
            return self.api_token, None
        token = self.read_token()
        if token is None:
            self.data_dir.mkdir(parents=True, exist_ok=True)
            token = secrets.token_urlsafe(32)
            self.token_file.touch(mode=0o600)
            self.token_file.write_text(token + "\n")
        return token, self.token_file


@lru_cache
def get_settings() -> Settings:
    return Settings()
