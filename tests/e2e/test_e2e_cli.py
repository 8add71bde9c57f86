"""`tcopt up` and the CLI client, as a user runs them: start, submit, follow, export, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx
from e2e_support import free_port, wait_for

TCOPT = str(Path(sys.executable).parent / "tcopt")  # the installed console script


def tcopt(*args: str, env: dict, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([TCOPT, *args], env=env, capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip


def descendants(pid: int) -> set[int]:
    found = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    if int(stat.read().rsplit(")", 1)[1].split()[1]) == pid:
                        found.add(int(entry))
            except OSError:
                continue
    return found


def test_up_submit_status_export_and_ctrl_c(tmp_path):
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "BROKER_URL")}
    env |= {"TCOPT_DATA_DIR": str(tmp_path / "data"), "TCOPT_API_PORT": str(port)}
    env.pop("TCOPT_API_TOKEN", None)
    up = subprocess.Popen([TCOPT, "up", "--workers", "1", "--no-dashboard"], env=env,
                          stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        wait_for(lambda: up.poll() is not None or _healthy(port), 90, "the API of tcopt up")
        assert up.poll() is None, "tcopt up exited"
        children = descendants(up.pid)
        assert len(children) == 2  # the API and one worker
        token_file = tmp_path / "data" / "api_token"
        assert token_file.is_file() and oct(token_file.stat().st_mode)[-3:] == "600"

        submitted = tcopt("submit", "reaching", "--target", "0.36", "-0.23", "0.5",
                          "--solver", "bo", "--budget", "3", env=env)  # fmt: skip
        assert submitted.returncode == 0, submitted.stderr
        study_id = submitted.stdout.split()[1]
        status = tcopt("status", study_id, "--follow", env=env)
        assert status.returncode == 0, status.stderr
        assert f"study {study_id}" in status.stdout and "done" in status.stdout
        assert "evaluations" in status.stderr  # the progress bar

        swept = tcopt("sweep", "reaching", "--targets", "random:1:4", "--solvers", "bo",
                      "--budget", "2", "--follow", env=env)  # fmt: skip
        assert swept.returncode == 0, swept.stderr
        assert "bo     " in swept.stdout and "evaluations" in swept.stdout
        sweep_id = swept.stdout.split()[1]
        exported = tcopt("export", sweep_id, "--format", "json", env=env)
        rows = json.loads(exported.stdout)
        assert len(rows) == 1 and rows[0]["state"] == "done"

        wrong = tcopt("status", study_id, env=env | {"TCOPT_API_TOKEN": "wrong"})
        assert wrong.returncode == 2 and "rejected the token" in wrong.stderr
        missing = tcopt("status", "9999", env=env)
        assert missing.returncode == 2 and "404" in missing.stderr
    finally:
        up.send_signal(signal.SIGINT)
        output, _ = up.communicate(timeout=60)
    assert up.returncode == 0
    assert "stopping" in output and f"http://127.0.0.1:{port}" in output
    for pid in children:
        assert not os.path.exists(f"/proc/{pid}") or _zombie(pid), pid


def test_ctrl_c_stops_a_stack_started_as_a_background_job(tmp_path):
    """`tcopt up &` from a script starts with SIGINT ignored (the shell's rule for background
    jobs); SIGINT still stops the stack and its children."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "BROKER_URL")}
    env |= {"TCOPT_DATA_DIR": str(tmp_path / "data"), "TCOPT_API_PORT": str(port)}
    up = subprocess.Popen([TCOPT, "up", "--workers", "1", "--no-dashboard"], env=env,
                          stdout=subprocess.PIPE, text=True,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        for line in up.stdout:  # the stack is up and watching its children
            if "Ctrl-C stops everything" in line:
                break
        children = descendants(up.pid)
        assert up.poll() is None and len(children) == 2
    finally:
        up.send_signal(signal.SIGINT)
        output, _ = up.communicate(timeout=60)
    assert up.returncode == 0 and "stopping" in output
    for pid in children:
        assert not os.path.exists(f"/proc/{pid}") or _zombie(pid), pid


def _healthy(port: int) -> bool:
    try:
        return httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200
    except httpx.TransportError:
        return False


def _zombie(pid: int) -> bool:
    with open(f"/proc/{pid}/stat") as stat:
        return stat.read().rsplit(")", 1)[1].split()[0] == "Z"
