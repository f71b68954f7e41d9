"""API keys and job ownership on the Celery engine (``slow``): a real redis-server, a
real ``auvplan worker`` and a real ``auvplan serve``.  Ownership lives in the job table,
which the API keeps whichever engine runs the jobs: the same answers as on the embedded
engine (tests/service/test_api_keys.py)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.service.celery_cluster import Cluster, needs_redis
from tests.service.live import LiveServer
from tests.service.test_jobs_celery import refinement

pytestmark = [pytest.mark.slow, needs_redis]

ALPHA, BETA = "celery-alpha-key", "celery-beta-key"


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


@pytest.fixture
def server(tmp_path: Path) -> Iterator[LiveServer]:
    cluster = Cluster(tmp_path / "cluster", size=1).start()
    env = {
        "AUVPLAN_JOBS_BACKEND": "celery",
        "AUVPLAN_BROKER_URL": cluster.url,
        "AUVPLAN_PLAN_WORKERS": "0",
        "AUVPLAN_API_KEYS": f"{ALPHA},{BETA}",
        "AUVPLAN_MAX_JOBS_PER_KEY": "1",
    }
    try:
        with LiveServer(tmp_path / "jobs.sqlite3", env=env) as live:
            yield live
    finally:
        cluster.stop()


def test_keys_and_quotas_on_the_celery_engine(server: LiveServer) -> None:
    url = server.url
    assert httpx.get(f"{url}/v1/refinements", timeout=10).status_code == 401
    r = httpx.post(f"{url}/v1/refinements", json=refinement(120), headers=bearer(ALPHA), timeout=30)
    assert r.status_code == 202, r.text
    job_url = url + r.headers["location"]
    # while it is queued or running: the second key sees nothing, cancels nothing
    assert httpx.get(job_url, headers=bearer(BETA), timeout=10).status_code == 404
    assert httpx.delete(job_url, headers=bearer(BETA), timeout=10).status_code == 404
    assert httpx.get(f"{url}/v1/refinements", headers=bearer(BETA), timeout=10).json() == []
    # and the first key is at its quota of 1 (its solve of 120 intervals takes seconds;
    # these requests, milliseconds)
    over = httpx.post(f"{url}/v1/refinements", json=refinement(), headers=bearer(ALPHA), timeout=30)
    assert over.status_code == 429 and over.headers["retry-after"] == "10", over.text
    assert over.json()["type"] == "/problems/too-many-jobs"
    assert (
        httpx.post(
            f"{url}/v1/refinements", json=refinement(), headers=bearer(BETA), timeout=30
        ).status_code
        == 202
    )
    deadline = time.monotonic() + 240
    while (job := httpx.get(job_url, params={"wait": 5}, headers=bearer(ALPHA), timeout=15).json())[
        "state"
    ] in ("queued", "running"):
        assert time.monotonic() < deadline
    assert job["state"] == "succeeded", job["error"]  # not cancelled by the other key
    assert job["attempts"] == 1
    listed = httpx.get(f"{url}/v1/refinements", headers=bearer(ALPHA), timeout=10).json()
    assert [j["id"] for j in listed] == [job["id"]]
