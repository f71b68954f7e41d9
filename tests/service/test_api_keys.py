"""API keys and job ownership (service/auth.py), on the embedded engine: no key is 401,
another key's job is 404 (get, cancel, files) and missing from lists, a key past its
quota is 429 with Retry-After, the job table holds the key's SHA-256 digest and never
the key.  The refinement kind runs :func:`hold` here (a job that stays running until
cancelled), so that quotas count jobs that are really queued or running."""

from __future__ import annotations

import hashlib
import logging
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from service.app import create_app
from service.auth import ApiKeys, key_digest
from service.settings import Settings
from service.tasks import JOB_TASKS
from tests.service.test_api_refinements import small_refinement

ALPHA, BETA = "alpha-key-0123456789", "beta-key-9876543210"


def hold(request: dict[str, Any]) -> dict[str, Any]:
    """A job that runs for a minute (the tests cancel it): in a solver process."""
    time.sleep(60.0)
    return {"status": "solved"}


HOLD_TASKS = {**JOB_TASKS, "refinement": "tests.service.test_api_keys:hold"}


def keyed_settings(tmp_path: Path, **extra: Any) -> Settings:
    values: dict[str, Any] = {
        "db_path": tmp_path / "jobs.sqlite3",
        "workers": 1,
        "plan_workers": 0,
        "warm_up": False,
        "api_keys": SecretStr(f"{ALPHA}, {BETA}"),
        "max_jobs_per_key": 2,
        **extra,
    }
    return Settings(**values)


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


@pytest.fixture
def keyed(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(keyed_settings(tmp_path), tasks=HOLD_TASKS)
    with TestClient(app, raise_server_exceptions=False) as client:
        yield client
        for key in (ALPHA, BETA):  # end the held jobs
            for job in client.get("/v1/refinements", headers=bearer(key)).json():
                if job["state"] in ("queued", "running"):
                    client.delete(f"/v1/refinements/{job['id']}", headers=bearer(key))


def post_job(client: TestClient, key: str) -> Any:
    return client.post("/v1/refinements", json=small_refinement(), headers=bearer(key))


def test_no_key_or_a_wrong_key_is_401_with_a_bearer_challenge(keyed: TestClient) -> None:
    for method, path in (
        ("GET", "/v1/refinements"),
        ("POST", "/v1/refinements"),
        ("GET", "/v1/vehicles"),
        ("GET", "/metrics"),
        ("GET", "/v1/missions/survey/jobs"),
        ("GET", "/no/such/path"),
    ):
        r = keyed.request(method, path)
        assert r.status_code == 401, (method, path, r.text)
        assert r.headers["content-type"] == "application/problem+json"
        assert r.headers["www-authenticate"] == 'Bearer realm="auvplan"'
        body = r.json()
        assert body["status"] == 401 and body["field"] == "header.authorization"
        assert body["type"] == "/problems/unauthorized" and body["instance"] == path
        assert body["request_id"] == r.headers["x-request-id"]
    wrong = keyed.get("/v1/refinements", headers=bearer(ALPHA + "x"))
    assert wrong.status_code == 401
    assert 'error="invalid_token"' in wrong.headers["www-authenticate"]
    basic = keyed.get("/v1/refinements", headers={"Authorization": f"Basic {ALPHA}"})
    assert basic.status_code == 401
    # probes and the documentation stay open
    for path in ("/healthz", "/readyz", "/docs", "/redoc", "/openapi.json"):
        assert keyed.get(path).status_code == 200, path
    assert keyed.get("/static/docs/swagger-ui.css").status_code == 200
    assert keyed.get("/v1/vehicles", headers=bearer(BETA)).status_code == 200


def test_a_second_key_can_neither_see_nor_cancel_the_first_keys_job(keyed: TestClient) -> None:
    created = post_job(keyed, ALPHA)
    assert created.status_code == 202, created.text
    job_id = created.json()["id"]
    url = f"/v1/refinements/{job_id}"
    for method, path in (
        ("GET", url),
        ("DELETE", url),
        ("GET", f"{url}/controls.csv"),
        ("GET", f"{url}/samples.csv"),
        ("GET", f"{url}/path.geojson?latitude_deg=41.5&longitude_deg=-70.7"),
    ):
        r = keyed.request(method, path, headers=bearer(BETA))
        assert r.status_code == 404, (method, path, r.text)
        assert r.json()["field"] == "path.job_id"
    # the same answer as for an id that does not exist: an id says nothing
    missing = keyed.get("/v1/refinements/" + "0" * 32, headers=bearer(BETA))
    assert missing.status_code == 404 and missing.json()["detail"].startswith("no refinement job")
    assert keyed.get("/v1/refinements", headers=bearer(BETA)).json() == []
    mine = keyed.get(url, headers=bearer(ALPHA))
    assert mine.status_code == 200 and mine.json()["state"] in ("queued", "running")
    assert [j["id"] for j in keyed.get("/v1/refinements", headers=bearer(ALPHA)).json()] == [job_id]
    cancelled = keyed.delete(url, headers=bearer(ALPHA))
    assert cancelled.status_code == 200 and cancelled.json()["state"] == "cancelled"


def test_a_key_past_its_quota_gets_429_with_retry_after(keyed: TestClient) -> None:
    first = [post_job(keyed, ALPHA) for _ in range(2)]
    assert [r.status_code for r in first] == [202, 202]
    over = post_job(keyed, ALPHA)
    assert over.status_code == 429, over.text
    assert over.headers["content-type"] == "application/problem+json"
    assert over.headers["retry-after"] == "10"
    problem = over.json()
    assert problem["type"] == "/problems/too-many-jobs" and "limit 2 per key" in problem["detail"]
    # the quota is the key's: another key still submits
    assert post_job(keyed, BETA).status_code == 202
    # one of the first key's jobs ends: it may submit again
    ended = keyed.delete(f"/v1/refinements/{first[0].json()['id']}", headers=bearer(ALPHA))
    assert ended.status_code == 200
    assert post_job(keyed, ALPHA).status_code == 202


def test_the_job_table_holds_the_digest_of_the_key_never_the_key(
    keyed: TestClient, tmp_path: Path
) -> None:
    job_id = post_job(keyed, ALPHA).json()["id"]
    db = sqlite3.connect(tmp_path / "jobs.sqlite3")
    try:
        rows = db.execute("SELECT * FROM jobs").fetchall()
        (owner,) = db.execute("SELECT owner FROM jobs WHERE id = ?", (job_id,)).fetchone()
    finally:
        db.close()
    assert owner == hashlib.sha256(ALPHA.encode()).hexdigest()
    assert not any(ALPHA in str(value) for row in rows for value in row)


def test_keys_from_a_file_of_digests(tmp_path: Path) -> None:
    keys_file = tmp_path / "keys.txt"
    digest = hashlib.sha256(b"from-the-file").hexdigest()
    keys_file.write_text(f"# the operators' keys\n\n{digest.upper()}\n")
    settings = keyed_settings(tmp_path, api_keys=None, api_keys_file=keys_file)
    with TestClient(create_app(settings, tasks=HOLD_TASKS)) as client:
        assert client.get("/v1/refinements", headers=bearer("from-the-file")).status_code == 200
        assert client.get("/v1/refinements", headers=bearer(ALPHA)).status_code == 401
    keys_file.write_text(f"{digest}\nnot-a-digest\n")
    with pytest.raises(ValueError, match="line 2 is not a SHA-256 hex digest"):
        create_app(settings)
    missing = keyed_settings(tmp_path, api_keys=None, api_keys_file=tmp_path / "absent")
    with pytest.raises(ValueError, match="cannot read"):
        create_app(missing)


def test_metrics_may_be_left_open(tmp_path: Path) -> None:
    settings = keyed_settings(tmp_path, metrics_need_key=False)
    with TestClient(create_app(settings, tasks=HOLD_TASKS)) as client:
        assert client.get("/metrics").status_code == 200
        assert client.get("/v1/refinements").status_code == 401


def test_the_key_comparison_checks_every_digest() -> None:
    keys = ApiKeys((key_digest("a"), key_digest("b"), key_digest("c")))
    assert keys.owner("b") == hashlib.sha256(b"b").hexdigest()
    assert keys.owner("d") is None and keys.owner("") is None
    assert not ApiKeys().enabled and ApiKeys((key_digest("a"),)).enabled


def test_without_keys_every_job_is_everyones_and_the_start_says_so(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    settings = keyed_settings(tmp_path, api_keys=None)
    app_logger = logging.getLogger("service.app")  # (which may not propagate to the root)
    app_logger.addHandler(caplog.handler)
    with TestClient(create_app(settings, tasks=HOLD_TASKS)) as client:
        created = client.post("/v1/refinements", json=small_refinement())
        assert created.status_code == 202
        job_id = created.json()["id"]
        # any caller, with or without a header, sees and cancels it
        listed = client.get("/v1/refinements", headers=bearer("anything")).json()
        assert [j["id"] for j in listed] == [job_id]
        assert client.delete(f"/v1/refinements/{job_id}").json()["state"] == "cancelled"
    app_logger.removeHandler(caplog.handler)
    assert any("no API keys configured" in r.getMessage() for r in caplog.records)


def test_the_openapi_document_declares_the_bearer_scheme_only_with_keys(
    keyed: TestClient, tmp_path: Path
) -> None:
    schema = keyed.get("/openapi.json").json()
    assert schema["components"]["securitySchemes"]["apiKey"] == {
        "type": "http",
        "scheme": "bearer",
        "description": "an API key: `Authorization: Bearer KEY`",
    }
    assert schema["paths"]["/v1/refinements"]["post"]["security"] == [{"apiKey": []}]
    assert schema["paths"]["/healthz"]["get"]["security"] == []
    open_settings = keyed_settings(tmp_path / "open", api_keys=None)
    with TestClient(create_app(open_settings, tasks=HOLD_TASKS)) as client:
        plain = client.get("/openapi.json").json()
    assert "securitySchemes" not in plain.get("components", {})
    assert "security" not in plain["paths"]["/v1/refinements"]["post"]
