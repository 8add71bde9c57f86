"""`tcopt up [--workers N]`: API, N workers and the dashboard on one machine.

Defaults to the embedded deployment (SQLite in WAL mode and Celery's filesystem broker under
the data folder), so nothing needs installing; DATABASE_URL and BROKER_URL switch it to
PostgreSQL and Redis. Each child runs in its own session, so that Ctrl-C reaches only this
process, which then stops the children cleanly (SIGTERM to each, SIGKILL after a grace period):
a terminal's SIGINT delivered to a Celery pool's children mid-write can deadlock the pool.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

import httpx

from services.cli import CLIError
from services.settings import Settings, get_settings
from services.store.migrate import upgrade

GRACE_S = 20.0


def worker_command(index: int, concurrency: int) -> list[str]:
    """A Celery worker that prints only what is wrong (--quiet: no banner; WARNING logs)."""
    return [
        sys.executable, "-m", "celery", "--quiet", "-A", "services.worker.app", "worker",
        "--loglevel=WARNING", f"--concurrency={concurrency}", "-n", f"worker{index}@%h",
        "--without-gossip", "--without-mingle", "--without-heartbeat",
    ]  # fmt: skip


def has_dashboard() -> bool:
    return importlib.util.find_spec("services.dashboard.__main__") is not None


@dataclass
class Stack:
    """The service's processes on this machine, started and stopped together."""

    settings: Settings
    workers: int = 1
    dashboard: bool = True
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)

    @property
    def api_url(self) -> str:
        return f"http://{self.settings.api_host}:{self.settings.api_port}"

    @property
    def dashboard_url(self) -> str | None:
        if not (self.dashboard and has_dashboard()):
            return None
        return f"http://{self.settings.dashboard_host}:{self.settings.dashboard_port}"

    def environment(self, token: str) -> dict[str, str]:
        """What every child needs to find the same database, broker and token."""
        s = self.settings
        return os.environ | {
            "TCOPT_DATA_DIR": str(s.data_dir.resolve()),
            "DATABASE_URL": s.db_url,
            "BROKER_URL": s.broker,
            "TCOPT_API_TOKEN": token,
            "TCOPT_WORKER_CONCURRENCY": str(s.worker_concurrency),
            "TCOPT_QUEUE": s.queue,
        }

    def commands(self) -> dict[str, list[str]]:
        s = self.settings
        commands = {
            "api": [sys.executable, "-m", "services.api", "--host", s.api_host,
                    "--port", str(s.api_port)],
        }  # fmt: skip
        for i in range(1, self.workers + 1):
            commands[f"worker{i}"] = worker_command(i, s.worker_concurrency)
        if self.dashboard_url:
            commands["dashboard"] = [sys.executable, "-m", "services.dashboard", "--host",
                                     s.dashboard_host, "--port", str(s.dashboard_port)]  # fmt: skip
        return commands

    def start(self, token: str) -> None:
        upgrade(self.settings.db_url)  # once here, before the children race to do it
        env = self.environment(token)
        for name, command in self.commands().items():
            self.processes[name] = subprocess.Popen(command, env=env, start_new_session=True)

    def wait_for_api(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check()
            try:
                if httpx.get(f"{self.api_url}/health", timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.3)
        raise CLIError(f"the API did not answer at {self.api_url} within {timeout_s:.0f} s")

    def check(self) -> None:
        """Raise if a child has exited."""
        for name, process in self.processes.items():
            if process.poll() is not None:
                raise CLIError(f"{name} exited with status {process.returncode}")

    def stop(self) -> None:
        for process in self.processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        for process in self.processes.values():
            try:
                process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
        self.processes.clear()

    def __enter__(self) -> Stack:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def announce(stack: Stack, token_file) -> None:
    s = stack.settings
    print(f"tcopt: API        {stack.api_url}  (OpenAPI docs: {stack.api_url}/docs)")
    if stack.dashboard_url:
        print(f"tcopt: dashboard  {stack.dashboard_url}")
    print(f"tcopt: workers    {stack.workers} x concurrency {s.worker_concurrency}")
    print(f"tcopt: database   {s.db_url}")
    print(
        f"tcopt: broker     {s.broker}" + (f" ({s.broker_folder})" if s.broker_url is None else "")
    )
    where = f"in {token_file}" if token_file else "from TCOPT_API_TOKEN"
    print(f"tcopt: API token  {where} (send it as 'Authorization: Bearer <token>')")


def settings_from(args) -> Settings:
    """The environment's settings with the command line's overrides."""
    if args.workers < 1:
        raise CLIError("--workers must be >= 1")
    flags = {"api_host": args.host, "api_port": args.port, "dashboard_port": args.dashboard_port}
    return get_settings().model_copy(update={k: v for k, v in flags.items() if v is not None})


def _interrupt(*_args) -> None:
    raise KeyboardInterrupt


def stop_on_signals() -> None:
    """Ctrl-C (SIGINT) and SIGTERM raise KeyboardInterrupt, which stops the stack. SIGINT is
    set explicitly: a shell starts background jobs with it ignored, which Python inherits."""
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def run_until_interrupted(stack: Stack) -> None:
    """Watch the children until Ctrl-C or SIGTERM (a child that dies stops everything)."""
    try:
        while True:
            stack.check()
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\ntcopt: stopping")


def cmd_up(args) -> int:
    stop_on_signals()
    settings = settings_from(args)
    token, token_file = settings.ensure_token()
    with Stack(settings, workers=args.workers, dashboard=not args.no_dashboard) as stack:
        stack.start(token)
        stack.wait_for_api()
        announce(stack, token_file)
        print("tcopt: running; Ctrl-C stops everything")
        run_until_interrupted(stack)
    return 0


def stack_options(p, workers: int) -> None:
    p.add_argument("--workers", type=int, default=workers, help=f"worker processes ({workers})")
    p.add_argument("--host", help="API host (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="API port (default 8000)")
    p.add_argument("--dashboard-port", type=int, help="dashboard port (default 8080)")
    p.add_argument("--no-dashboard", action="store_true")


def register(subparsers) -> None:
    p = subparsers.add_parser("up", help="start API, workers and dashboard on this machine")
    stack_options(p, workers=1)
    p.set_defaults(func=cmd_up)
