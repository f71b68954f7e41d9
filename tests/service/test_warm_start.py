"""Warm starts (``slow``): a real ``auvplan serve`` on an empty numba cache has compiled
the tracking kernels, and solved the example plan in its plan process, by the time
``/readyz`` first answers 200; without the warm-up nothing is compiled by then (so the
first request would pay: docs/deployment.md has the figures)."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from service.warm import warm_up_task
from tests.service.live import LiveServer

pytestmark = pytest.mark.slow

KERNELS = ("zero_order_hold_compiled", "riccati_sweep_compiled", "compress_gains_compiled")


def cached_kernels(cache: Path) -> set[str]:
    """The kernels with an index in numba's cache (``kernels.NAME-LINE.py311.nbi``)."""
    return {p.name.split(".")[1].split("-")[0] for p in cache.rglob("kernels.*.nbi")}


def serve(tmp_path: Path, warm_up: bool) -> tuple[LiveServer, Path]:
    cache = tmp_path / "numba"
    env = {
        "NUMBA_CACHE_DIR": str(cache),
        "AUVPLAN_RHS_CACHE_DIR": str(tmp_path / "rhs"),
        "AUVPLAN_PLAN_WORKERS": "1",
        "AUVPLAN_WARM_UP": "true" if warm_up else "false",
        "AUVPLAN_LOG_JSON": "true",
    }
    server = LiveServer(tmp_path / "jobs.sqlite3", env=env)
    return server.start(timeout_s=300), cache


def test_the_kernels_are_compiled_before_readyz_says_ready(tmp_path: Path) -> None:
    server, cache = serve(tmp_path, warm_up=True)
    try:
        compiled = cached_kernels(cache)  # at the first 200 of /readyz
        ready = httpx.get(f"{server.url}/readyz", timeout=5).json()
    finally:
        server.stop()
    assert set(KERNELS) <= compiled, compiled
    assert ready["status"] == "ready" and ready["plan_processes"] == 1
    records = [json.loads(line) for line in server.log_path.read_text().splitlines() if line]
    (warmed,) = [r for r in records if r["message"] == "solver processes warmed"]
    assert warmed["plan_s"] > 0 and warmed["kernels_s"] > 0  # the example plan was solved
    started = [r for r in records if r["message"] == "service started"]
    assert started and records.index(warmed) < records.index(started[0])


def test_without_the_warm_up_nothing_is_compiled_at_readiness(tmp_path: Path) -> None:
    server, cache = serve(tmp_path, warm_up=False)
    try:
        compiled = cached_kernels(cache)
    finally:
        server.stop()
    assert compiled == set()


def test_a_second_warm_up_in_one_process_is_free() -> None:
    first = warm_up_task({})
    again = warm_up_task({})
    assert again == {**first, "again": True}
