"""tcopt as a package people install: a wheel built from the checkout (`pip wheel .`, the
package build that compiles the rollout loop) goes into a fresh virtual environment with its
dependencies and nothing else, and `tcopt simulate` and `tcopt demo` run there, outside the
checkout, with their rollouts in the compiled loop.

The slowest test of the suite (one more compile of the loop, then the dependencies from pip's
cache); `pip install -e .` is what `make` does for the rest of the suite, whose
test_native_loading checks the same of it.
"""

from __future__ import annotations

import json
import os
import re
import sqlite3
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from e2e_support import free_port

pytestmark = pytest.mark.timeout(2400)  # the wheel's compile, on a busy machine

ROOT = Path(__file__).resolve().parents[2]
PINNED = ("libpinocchio", "proxsuite", "mujoco-core", "cmeel-eigen")
"""The packages whose headers and libraries the compiled loop is built against."""


def _pins(requirements: list[str]) -> dict[str, str]:
    pins = {}
    for requirement in requirements:
        match = re.fullmatch(r"([A-Za-z0-9_.-]+)(\[[^]]*\])?==([^;\s]+)", requirement)
        if match:
            pins[match[1]] = match[3]
    return pins


def test_the_build_pins_the_versions_that_run_it():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    build = _pins(project["build-system"]["requires"])
    runtime = _pins(project["project"]["dependencies"])
    for name in PINNED:
        assert name in build and build[name] == runtime.get(name), name
    assert runtime["pin"] == runtime["libpinocchio"] and runtime["mujoco"] == runtime["mujoco-core"]


def _run(*command, **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run(command, capture_output=True, text=True, timeout=1800, **kwargs)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> Path:
    """A fresh virtual environment holding the wheel built from the checkout."""
    tmp = tmp_path_factory.mktemp("install")
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "wheel"),
         str(ROOT))  # fmt: skip
    (wheel,) = (tmp / "wheel").glob("tcopt-*.whl")
    _run(sys.executable, "-m", "venv", str(tmp / "venv"))
    _run(str(tmp / "venv" / "bin" / "pip"), "install", "-q", str(wheel))
    return tmp / "venv"


def _outside(tmp_path: Path) -> dict:
    """An environment that finds nothing of the checkout (run from tmp_path)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "DATABASE_URL", "BROKER_URL", "TCOPT_API_TOKEN")}  # fmt: skip
    return env | {"TCOPT_DATA_DIR": str(tmp_path / "data")}


def test_simulate_from_the_wheel_runs_the_compiled_loop(venv, tmp_path):
    where = _run(str(venv / "bin" / "python"), "-c", "import core; print(core.__file__)",
                 cwd=tmp_path, env=_outside(tmp_path))  # fmt: skip
    assert where.stdout.startswith(str(venv))
    done = _run(str(venv / "bin" / "tcopt"), "simulate", "reaching", "--target", "0.25",
                "-0.22", "0.60", "--json", cwd=tmp_path, env=_outside(tmp_path))  # fmt: skip
    assert json.loads(done.stdout)["loop"] == "compiled"
    assert done.stderr == ""


def test_demo_from_the_wheel_migrates_and_its_workers_run_the_compiled_loop(venv, tmp_path):
    done = _run(str(venv / "bin" / "tcopt"), "demo", "--exit", "--targets", "1", "--budget",
                "3", "--workers", "1", "--port", str(free_port()), "--dashboard-port",
                str(free_port()), cwd=tmp_path, env=_outside(tmp_path))  # fmt: skip
    assert "done" in done.stdout
    with sqlite3.connect(tmp_path / "data" / "tcopt.db") as db:
        summaries = [json.loads(row[0]) for row in db.execute("SELECT summary FROM rollouts")]
    assert summaries and {s["loop"] for s in summaries} == {"compiled"}
