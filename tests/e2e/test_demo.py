"""`tcopt demo` as a newcomer runs it (`make demo`): the sweep runs to its end, then the stack
stays up with the dashboard on it until Ctrl-C, and nothing but tcopt's own lines is printed
(the workers' logs are quiet when nothing is wrong)."""

from __future__ import annotations

import os
import signal
import subprocess

import httpx
from e2e_support import free_port
from test_e2e_cli import TCOPT, descendants

DEMO = ("demo", "--targets", "1", "--budget", "3", "--workers", "1")


def demo_env(data_dir) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("DATABASE_URL", "BROKER_URL", "TCOPT_API_TOKEN")}  # fmt: skip
    return env | {"TCOPT_DATA_DIR": str(data_dir)}


def test_demo_ends_on_the_dashboard_until_ctrl_c(tmp_path):
    api, dashboard = free_port(), free_port()
    demo = subprocess.Popen(
        [TCOPT, *DEMO, "--port", str(api), "--dashboard-port", str(dashboard)],
        env=demo_env(tmp_path / "data"), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)  # fmt: skip
    lines = []
    try:
        for line in demo.stdout:
            lines.append(line)
            if "Ctrl-C stops everything" in line:
                break
        assert demo.poll() is None, "".join(lines)
        assert httpx.get(f"http://127.0.0.1:{dashboard}", timeout=30).status_code == 200
        children = descendants(demo.pid)
        assert len(children) == 3  # API, worker, dashboard
    finally:
        demo.send_signal(signal.SIGINT)
        rest, _ = demo.communicate(timeout=90)
    output = "".join(lines) + rest
    assert demo.returncode == 0, output
    assert f"Open http://127.0.0.1:{dashboard} in a browser" in output
    assert "'sweep 1' of its 'Open' menu" in output and "stopping" in output
    quiet = ("warning", "error", "traceback", "no hostname", "superuser", "rollout loop")
    assert not [line for line in output.splitlines()
                if any(word in line.lower() for word in quiet)], output  # fmt: skip
    assert "viser" not in output and "[queues]" not in output and "[config]" not in output
    for pid in children:
        assert not os.path.exists(f"/proc/{pid}") or _zombie(pid), pid


def _zombie(pid: int) -> bool:
    with open(f"/proc/{pid}/stat") as stat:
        return stat.read().rsplit(")", 1)[1].split()[0] == "Z"
