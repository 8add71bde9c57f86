"""API latency under load: N concurrent loopback clients for T seconds (default 50 x 30 s).

Each client sends GET requests back to back, cycling through a sweep summary, a page of
the sweep's studies and /health, on the data set of `bench/service_latency.py` (one sweep of
200 studies, 10,000 rollouts) in a scratch PostgreSQL database served by a real API process.
Bounded: the clients stop at the deadline and every request has a 30 s timeout.

Run: .venv/bin/python bench/api_load.py [--clients 50] [--seconds 30]
"""

from __future__ import annotations

import argparse
import asyncio
import time

import httpx
import numpy as np
from service_common import TOKEN, free_port
from service_latency import populate

from services.cli.up import Stack
from services.settings import Settings
from services.store.migrate import upgrade
from services.store.scratch import scratch_database


async def client(base: str, paths: list[str], deadline: float, out: list, errors: list,
                 offset: int) -> None:
    headers = {"Authorization": f"Bearer {TOKEN}"}
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=30) as http:
        i = offset
        while time.perf_counter() < deadline:
            path = paths[i % len(paths)]
            started = time.perf_counter()
            try:
                response = await http.get(path)
                ok = response.status_code == 200
            except httpx.HTTPError:
                ok = False
            (out if ok else errors).append((path, time.perf_counter() - started))
            i += 1


async def load(base: str, paths: list[str], clients: int, seconds: float):
    deadline = time.perf_counter() + seconds
    out, errors = [], []
    await asyncio.gather(*(client(base, paths, deadline, out, errors, k)
                           for k in range(clients)))  # fmt: skip
    return out, errors


def report(out: list, errors: list, paths: list[str], clients: int, seconds: float) -> None:
    print(f"{clients} concurrent clients for {seconds:.0f} s: {len(out)} requests "
          f"({len(out) / seconds:.0f}/s), {len(errors)} errors")
    for path in ("all", *paths):
        ms = 1000 * np.array([t for p, t in out if path in ("all", p)])
        if len(ms):
            print(f"GET {path:34} n {len(ms):6d}  p50 {np.percentile(ms, 50):7.1f} ms  "
                  f"p95 {np.percentile(ms, 95):7.1f} ms  p99 {np.percentile(ms, 99):7.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    if not (1 <= args.clients <= 200 and 0 < args.seconds <= 120):
        parser.error("--clients must be in [1, 200] and --seconds in (0, 120]")
    with scratch_database("load") as url:
        upgrade(url)
        sweep_id = populate(url)
        settings = Settings(database_url=url, api_token=TOKEN, api_port=free_port())
        with Stack(settings, workers=0, dashboard=False) as stack:
            stack.start(TOKEN)
            stack.wait_for_api()
            paths = [f"/sweeps/{sweep_id}", f"/studies?sweep_id={sweep_id}&limit=50", "/health"]
            out, errors = asyncio.run(load(stack.api_url, paths, args.clients, args.seconds))
    report(out, errors, paths, args.clients, args.seconds)


if __name__ == "__main__":
    main()
