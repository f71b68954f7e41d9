"""Load tests (``-m slow``): the event loop stays responsive while both cores solve.

The latency itself (p99 against the 50 ms target) is measured by
``bench/bench_healthz.py``, not asserted here: the machines are shared and noisy."""

from __future__ import annotations

import copy
import time
from pathlib import Path

import httpx
import pytest

from service.schemas.refinements import RefineRequest
from tests.service.live import LiveServer

pytestmark = pytest.mark.slow


def long_refinement(k: int) -> dict[str, object]:
    body = copy.deepcopy(RefineRequest.model_config["json_schema_extra"]["examples"][0])
    body["refine"].update(intervals=120 + k, objective="time", horizon_s=[10.0, 80.0])
    return body


def test_healthz_answers_while_both_cores_solve(tmp_path: Path) -> None:
    with LiveServer(tmp_path / "jobs.sqlite3", workers=2) as server:
        locations = []
        for k in range(4):  # two running, two queued
            r = httpx.post(f"{server.url}/v1/refinements", json=long_refinement(k), timeout=30)
            assert r.status_code == 202
            locations.append(server.url + r.headers["location"])
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            ready = httpx.get(f"{server.url}/readyz", timeout=5).json()
            if ready["jobs"]["running"] == 2:
                break
            time.sleep(0.05)
        latencies = []
        with httpx.Client(timeout=5) as client:
            for _ in range(400):
                t0 = time.perf_counter()
                assert client.get(f"{server.url}/healthz").status_code == 200
                latencies.append(time.perf_counter() - t0)
                time.sleep(0.005)
            running = client.get(f"{server.url}/readyz").json()["jobs"]["running"]
        for url in locations:
            httpx.delete(url, timeout=10)
        latencies.sort()
        p99 = latencies[int(0.99 * (len(latencies) - 1))]
        print(
            f"/healthz while solving: p50 {1000 * latencies[len(latencies) // 2]:.2f} ms, "
            f"p99 {1000 * p99:.2f} ms"
        )
        # every request was answered while two solves ran: they are not on the event loop
        assert running == 2, "the solves ended before the measurement did"
