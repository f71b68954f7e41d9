"""The service-wide job limit (``service/auth.py``'s :func:`check_quota`,
``max_queued_jobs``), beside the per-key quota that ``tests/service/test_api_keys.py``
checks: a 429 problem of type ``/problems/too-many-jobs`` with the configured
``Retry-After``, counted over every key's queued and running jobs (and over all jobs
without keys), the service's refusal (no field) and not a key's (``field``
``header.authorization``).  The refinement kind holds its job running (:func:`hold`)
until the test cancels it."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings
from tests.service.test_api_keys import ALPHA, BETA, HOLD_TASKS, bearer, keyed_settings, post_job
from tests.service.test_api_refinements import small_refinement


def _end_jobs(client: TestClient, headers: dict[str, str]) -> None:
    for job in client.get("/v1/refinements", headers=headers).json():
        if job["state"] in ("queued", "running"):
            client.delete(f"/v1/refinements/{job['id']}", headers=headers)


@pytest.fixture
def limited(tmp_path: Path) -> Iterator[TestClient]:
    # 3 jobs at once for the service, 2 per key, Retry-After 7 s (not the default 10:
    # the setting is what the header says)
    settings = keyed_settings(tmp_path, max_queued_jobs=3, retry_after_s=7)
    with TestClient(create_app(settings, tasks=HOLD_TASKS), raise_server_exceptions=False) as c:
        yield c
        for key in (ALPHA, BETA):
            _end_jobs(c, bearer(key))


def _too_many(response: Any, retry_after: str) -> dict[str, Any]:
    assert response.status_code == 429, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert response.headers["retry-after"] == retry_after
    problem: dict[str, Any] = response.json()
    assert problem["type"] == "/problems/too-many-jobs", problem
    return problem


def test_the_service_wide_limit_counts_every_key_s_jobs(limited: TestClient) -> None:
    assert [post_job(limited, ALPHA).status_code for _ in range(2)] == [202, 202]
    assert post_job(limited, BETA).status_code == 202  # 3 active: the limit reached
    # beta has 1 of its 2: it is the service's limit that refuses, and says so
    problem = _too_many(post_job(limited, BETA), "7")
    assert "3 jobs are queued or running (limit 3)" in problem["detail"], problem
    assert problem.get("field") != "header.authorization", problem
    # one job ends: beta may submit again (the limit counts active jobs only)
    first = limited.get("/v1/refinements", headers=bearer(ALPHA)).json()[0]
    assert (
        limited.delete(f"/v1/refinements/{first['id']}", headers=bearer(ALPHA)).status_code == 200
    )
    assert post_job(limited, BETA).status_code == 202


def test_the_key_s_quota_names_the_key(limited: TestClient) -> None:
    # under the service's limit (2 of 3), a key past its own 2 is refused as the key's
    assert [post_job(limited, ALPHA).status_code for _ in range(2)] == [202, 202]
    problem = _too_many(post_job(limited, ALPHA), "7")
    assert problem["field"] == "header.authorization" and "limit 2 per key" in problem["detail"]


def test_without_keys_the_limit_counts_all_jobs(tmp_path: Path) -> None:
    settings = Settings(
        db_path=tmp_path / "jobs.sqlite3", workers=1, plan_workers=0, warm_up=False,
        max_queued_jobs=2,
    )  # fmt: skip
    with TestClient(create_app(settings, tasks=HOLD_TASKS), raise_server_exceptions=False) as c:
        try:
            posted = [c.post("/v1/refinements", json=small_refinement()) for _ in range(2)]
            assert [r.status_code for r in posted] == [202, 202]
            over = c.post("/v1/refinements", json=small_refinement())
            problem = _too_many(over, str(Settings().retry_after_s))
            assert "(limit 2)" in problem["detail"], problem
        finally:
            _end_jobs(c, {})
