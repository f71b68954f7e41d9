"""Benchmark of the HTTP service: kinematic plans over loopback against in-process calls.

Starts ``auvplan serve`` on a loopback port (its own job store in a temporary
directory, ``--plan-workers`` solver processes for plans), sends plan requests
from ``--clients`` concurrent HTTP clients for ``--seconds``, and prints plans per
second and the p50/p99 latency: distinct requests (the goal moved by a millimetre
each time, so that every one is solved) and one request repeated (answered from the
server's plan cache: the planner is seeded, so the same request gives the same plan).
Then the same plans are made in this process, sequentially and in a pool of as many
processes as the server has, and the ratios (HTTP / in-process) are the service's
overhead.  No timed asserts.  Target of
issue 5: at least 100 plans per second on 2 cores.

The plan is a straight surge of 20 m by REMUS 100 (paper) on its propeller and rudder
(``--plan straight``, a single kinematic motion with its simulation check), or the
schema's example (``--plan example``: a turn through 180 degrees, a search over
segment sequences).

Run: ``.venv/bin/python bench/bench_http.py [--seconds 10] [--clients 8]``.
"""

from __future__ import annotations

import argparse
import asyncio
import copy
import os
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.schemas.plans import PlanRequest  # noqa: E402
from service.tasks import run_plan_task  # noqa: E402
from tests.service.live import LiveServer  # noqa: E402

TARGET_PLANS_PER_S = 100.0


def plan_body(kind: str) -> dict[str, Any]:
    body = copy.deepcopy(PlanRequest.model_config["json_schema_extra"]["examples"][0])
    if kind == "straight":
        body["goal"] = {"position": [20.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}
    return body


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[k]


def distinct(body: dict[str, Any], k: int) -> dict[str, Any]:
    """The plan with its goal moved by ``k`` mm: a new request, solved afresh."""
    other = copy.deepcopy(body)
    other["goal"]["position"][0] += 1e-3 * k
    return other


async def http_load(
    url: str, body: dict[str, Any], clients: int, seconds: float, *, repeat: bool
) -> list[float]:
    latencies: list[float] = []
    errors = 0
    counter = 0
    stop = time.perf_counter() + seconds

    async def client(http: httpx.AsyncClient) -> None:
        nonlocal errors, counter
        while time.perf_counter() < stop:
            counter += 1
            request = body if repeat else distinct(body, counter)
            t0 = time.perf_counter()
            r = await http.post(f"{url}/v1/plans", json=request)
            if r.status_code == 200:
                latencies.append(time.perf_counter() - t0)
            else:
                errors += 1

    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(timeout=120, limits=limits) as http:
        await asyncio.gather(*(client(http) for _ in range(clients)))
    if errors:
        print(f"  {errors} requests failed")
    return latencies


def in_process_sequential(body: dict[str, Any], seconds: float) -> list[float]:
    run_plan_task(body)  # imports and caches, as the server's workers have done
    times = []
    stop = time.perf_counter() + seconds
    while time.perf_counter() < stop:
        t0 = time.perf_counter()
        run_plan_task(body)
        times.append(time.perf_counter() - t0)
    return times


def in_process_pool(body: dict[str, Any], workers: int, seconds: float) -> tuple[int, float]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(run_plan_task, [body] * (2 * workers)))  # warm every worker
        started = time.perf_counter()
        done = 0
        while time.perf_counter() - started < seconds:
            list(pool.map(run_plan_task, [body] * (4 * workers)))
            done += 4 * workers
        return done, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--plan-workers", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--plan", choices=("straight", "example"), default="straight")
    args = parser.parse_args()
    body = plan_body(args.plan)
    print(f"plan: {args.plan}; {os.cpu_count()} cores; {args.plan_workers} plan processes")

    with tempfile.TemporaryDirectory() as tmp:
        server = LiveServer(
            Path(tmp) / "jobs.sqlite3",
            workers=1,
            env={"AUVPLAN_PLAN_WORKERS": str(args.plan_workers), "AUVPLAN_LOG_LEVEL": "warning"},
        )
        with server:
            # warm the plan processes (imports, caches) before measuring
            for k in range(2 * args.plan_workers):
                httpx.post(f"{server.url}/v1/plans", json=distinct(body, -k - 1), timeout=120)
            latencies = asyncio.run(
                http_load(server.url, body, args.clients, args.seconds, repeat=False)
            )
            repeated = asyncio.run(
                http_load(server.url, body, args.clients, min(args.seconds, 5.0), repeat=True)
            )
    http_rate = len(latencies) / args.seconds
    print(
        f"HTTP, {args.clients} clients, distinct plans: {http_rate:.1f} plans/s, "
        f"p50 {1000 * percentile(latencies, 50):.1f} ms, "
        f"p99 {1000 * percentile(latencies, 99):.1f} ms ({len(latencies)} plans)"
    )
    cached_rate = len(repeated) / min(args.seconds, 5.0)
    print(
        f"HTTP, {args.clients} clients, one plan repeated (the server's plan cache): "
        f"{cached_rate:.1f} plans/s, p50 {1000 * percentile(repeated, 50):.1f} ms, "
        f"p99 {1000 * percentile(repeated, 99):.1f} ms"
    )

    sequential = in_process_sequential(body, min(args.seconds, 5.0))
    seq_rate = 1.0 / statistics.mean(sequential)
    print(
        f"in process, sequential: {seq_rate:.1f} plans/s, "
        f"p50 {1000 * percentile(sequential, 50):.1f} ms, "
        f"p99 {1000 * percentile(sequential, 99):.1f} ms"
    )
    done, elapsed = in_process_pool(body, args.plan_workers, min(args.seconds, 5.0))
    pool_rate = done / elapsed
    print(f"in process, {args.plan_workers} processes: {pool_rate:.1f} plans/s")
    print(f"ratio HTTP / in-process pool: {http_rate / pool_rate:.2f}")
    print(f"ratio HTTP / in-process sequential: {http_rate / seq_rate:.2f}")
    print(
        f"target {TARGET_PLANS_PER_S:.0f} plans/s for distinct plans: "
        + ("met" if http_rate >= TARGET_PLANS_PER_S else f"not met ({http_rate:.1f})")
    )


if __name__ == "__main__":
    main()
