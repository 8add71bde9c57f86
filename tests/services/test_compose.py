"""docker-compose.yml and the Dockerfile, checked for structure (no Docker engine here)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
import yaml

from services.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
TCOPT_SERVICES = ("migrate", "api", "worker", "dashboard")


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def _defaults(value: str) -> str:
    """Compose's ${VAR:-default}, with the default."""
    return re.sub(r"\$\{\w+:-([^}]*)\}", r"\1", value)


def test_all_services_are_there(compose):
    assert set(compose["services"]) == {"redis", "postgres", *TCOPT_SERVICES}


def test_tcopt_services_share_one_image_and_start_after_the_migration(compose):
    services = compose["services"]
    for name in TCOPT_SERVICES:
        service = services[name]
        assert service["build"] == "." and service["image"] == "tcopt:latest", name
        if name != "migrate":
            assert service["depends_on"]["migrate"]["condition"] == (
                "service_completed_successfully"
            )
            assert service["depends_on"]["redis"]["condition"] == "service_healthy"
    assert services["migrate"]["depends_on"] == {"postgres": {"condition": "service_healthy"}}
    assert services["migrate"]["restart"] == "no"
    for name in ("redis", "postgres"):
        assert services[name]["healthcheck"]["test"]


def test_commands_name_real_modules(compose):
    services = compose["services"]
    assert services["migrate"]["command"] == ["python", "-m", "services.store.migrate"]
    assert services["api"]["command"][:3] == ["python", "-m", "services.api"]
    assert services["worker"]["command"][:4] == ["celery", "-A", "services.worker.app", "worker"]
    assert services["dashboard"]["command"][:3] == ["python", "-m", "services.dashboard"]
    for module in ("services.store.migrate", "services.api.__main__", "services.worker.app"):
        assert importlib.util.find_spec(module) is not None, module


def test_worker_scales_and_ports_stay_local(compose):
    worker = compose["services"]["worker"]
    assert not {"ports", "container_name", "hostname"} & set(worker)
    for name, service in compose["services"].items():
        for port in service.get("ports", []):
            assert port.startswith("127.0.0.1:"), (name, port)
    assert compose["services"]["api"]["ports"] == ["127.0.0.1:8000:8000"]
    assert compose["services"]["dashboard"]["ports"] == ["127.0.0.1:8080:8080"]


def test_environment_configures_the_scale_out_deployment(compose):
    env = {k: _defaults(str(v)) for k, v in compose["services"]["worker"]["environment"].items()}
    assert env["TCOPT_API_TOKEN"].startswith("${TCOPT_API_TOKEN:?")  # required, no default
    settings = Settings(database_url=env["DATABASE_URL"], broker_url=env["BROKER_URL"])
    assert settings.db_url == "postgresql+psycopg://tcopt:tcopt@postgres:5432/tcopt"
    assert settings.broker == "redis://redis:6379/0"
    postgres = compose["services"]["postgres"]["environment"]
    assert (postgres["POSTGRES_USER"], postgres["POSTGRES_DB"]) == ("tcopt", "tcopt")


def test_dockerfile_copies_what_exists():
    """The build stage copies what the package build needs from the checkout; the runtime
    stage installs the wheel it made."""
    text = (ROOT / "Dockerfile").read_text()
    copied = [p for line in text.splitlines()
              if line.startswith("COPY ") and "--from=" not in line
              for p in line.split()[1:-1]]  # fmt: skip
    assert {"core", "services", "CMakeLists.txt", "pyproject.toml", "README.md"} <= set(copied)
    for path in copied:
        assert (ROOT / path).exists(), path
    assert "pip wheel" in text and "pip install" in text and "USER tcopt" in text
