"""Refinement jobs through TestClient: 202 + Location, wait, read, cancel, export."""

from __future__ import annotations

import copy
import csv
import io
import time
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.schemas.refinements import RefineRequest

PROBLEM = "application/problem+json"


def small_refinement() -> dict[str, Any]:
    body = copy.deepcopy(RefineRequest.model_config["json_schema_extra"]["examples"][0])
    body["goal"] = {"position": [10.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}
    body["refine"].update(intervals=10, horizon_s=15.0)
    return body


def wait_for(client: TestClient, url: str, timeout_s: float = 60.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(url, params={"wait": 5}).json()
        if job["state"] not in ("queued", "running"):
            return job
    raise AssertionError(f"{url} did not finish")


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """One solved refinement, shared by the read and export tests."""
    from service.app import create_app
    from service.settings import Settings

    settings = Settings(
        db_path=tmp_path_factory.mktemp("refine") / "jobs.sqlite3", workers=1, plan_workers=0
    )
    with TestClient(create_app(settings)) as test_client:
        r = test_client.post("/v1/refinements", json=small_refinement(), params={"wait": 50})
        yield test_client, r


def test_post_answers_202_with_location_and_waits(finished: Any) -> None:
    client, r = finished
    assert r.status_code == 202
    job = r.json()
    assert r.headers["location"] == f"/v1/refinements/{job['id']}"
    assert job["links"]["self"] == r.headers["location"]
    job = wait_for(client, r.headers["location"])
    assert job["state"] == "succeeded", job
    assert job["result"]["status"] == "solved"
    assert job["error"] is None and job["attempts"] == 1
    assert job["result"]["input_names"] == ["T1", "T5"]
    # the answer is what /openapi.json says it is
    from service.routers.refinements import RefinementJob

    RefinementJob.model_validate(job)
    metrics = client.get("/metrics").text
    assert 'auvplan_solves_total{kind="refinement",status="succeeded:solved"} 1.0' in metrics


def test_exports_of_a_finished_refinement(finished: Any) -> None:
    client, r = finished
    url = wait_for(client, r.headers["location"])["links"]["self"]
    rows = list(csv.reader(io.StringIO(client.get(f"{url}/controls.csv").text)))
    assert rows[0] == ["t_s", "T1_N", "T5_N"] and len(rows) > 10
    samples = client.get(f"{url}/samples.csv")
    assert samples.headers["content-type"].startswith("text/csv")
    assert "north_m" in samples.text.splitlines()[0]
    png = client.get(f"{url}/figure.png")
    assert png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    geo = client.get(f"{url}/path.geojson", params={"latitude_deg": 41.5, "longitude_deg": -70.7})
    assert geo.headers["content-type"] == "application/geo+json"
    assert geo.json()["features"][0]["geometry"]["type"] == "LineString"
    assert client.get(f"{url}/path.geojson").status_code == 422  # origin required
    from missions.exports.formats import FORMATS

    for name, fmt in FORMATS.items():  # every mission file of the refined path
        r = client.get(
            f"{url}/{name}",
            params={"latitude_deg": 41.5, "longitude_deg": -70.7, "waypoint_spacing_m": 1.0},
        )
        assert r.status_code == 200, r.text
        assert r.headers["content-type"].startswith(fmt.media_type)


def test_finished_jobs_cannot_be_cancelled(finished: Any) -> None:
    client, r = finished
    url = wait_for(client, r.headers["location"])["links"]["self"]
    d = client.delete(url)
    assert d.status_code == 409 and d.headers["content-type"] == PROBLEM


def test_unknown_jobs_are_404(client: TestClient) -> None:
    for url in ("/v1/refinements/nope", "/v1/refinements/nope/figure.png"):
        r = client.get(url)
        assert r.status_code == 404 and r.headers["content-type"] == PROBLEM
    assert client.delete("/v1/refinements/nope").status_code == 404


def test_cancel_a_job(client: TestClient) -> None:
    body = small_refinement()
    body["refine"].update(intervals=150, horizon_s=[5.0, 60.0], objective="time")
    r = client.post("/v1/refinements", json=body)
    assert r.status_code == 202
    url = r.headers["location"]
    d = client.delete(url)
    assert d.status_code == 200, d.text
    job = d.json()
    assert job["state"] == "cancelled" and job["error"]["type"] == "/problems/cancelled"
    assert client.get(url).json()["state"] == "cancelled"
    assert client.get(f"{url}/controls.csv").status_code == 409  # nothing to export


def test_unsolved_refinement_fails_the_job_with_the_reason(client: TestClient) -> None:
    body = small_refinement()
    body["actuators"]["max_controls"] = [1.0, 1.0]  # 10 m in 2 s on 1 N: cannot
    body["refine"].update(horizon_s=2.0, max_iterations=60)
    r = client.post("/v1/refinements", json=body, params={"wait": 50})
    job = wait_for(client, r.headers["location"])
    assert job["state"] == "failed"
    assert job["error"]["type"].startswith("/problems/refinement-")
    assert job["result"] is not None and job["result"]["status"] != "solved"


def test_refinement_limits_and_domain_errors(client: TestClient) -> None:
    body = small_refinement()
    body["refine"]["intervals"] = 400
    r = client.post("/v1/refinements", json=body)
    assert r.status_code == 422 and r.json()["field"] == "body.refine.intervals"
    body = small_refinement()
    body["refine"]["horizon_s"] = 1e6
    r = client.post("/v1/refinements", json=body)
    assert r.status_code == 422 and r.json()["field"] == "body.refine.horizon_s"
    body = small_refinement()
    body["actuators"] = {"coordinates": [1, 1]}
    r = client.post("/v1/refinements", json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    assert r.json()["field"].startswith("body.actuators")


def test_list_of_jobs(finished: Any) -> None:
    client, r = finished
    wait_for(client, r.headers["location"])
    listed = client.get("/v1/refinements").json()
    ids = [j["id"] for j in listed]
    assert r.json()["id"] in ids
    assert set(listed[0]) == {
        "id",
        "kind",
        "state",
        "attempts",
        "created_at",
        "finished_at",
        "error",
        "links",
    }
    done = client.get("/v1/refinements", params={"state": "succeeded", "limit": 1}).json()
    assert len(done) == 1 and done[0]["state"] == "succeeded"
    assert client.get("/v1/refinements", params={"state": "lost"}).status_code == 422


def test_a_request_the_models_refuse_in_the_job_fails_it_as_a_domain_error(
    client: TestClient,
) -> None:
    # a time-optimal refinement over a fixed horizon: found only in the job (the
    # problem is built there); the job's error is the problem the synchronous path
    # answers, type and field included (it had neither a type nor the body's prefix).
    # (A trim the fins cannot hold was the case here; the trim is now solved when the
    # job is asked for, a 422: tests/service/test_api_physical.py.)
    body = small_refinement()
    body["refine"] = {**body["refine"], "objective": "time", "horizon_s": 40.0}
    r = client.post("/v1/refinements", json=body, params={"wait": 50})
    assert r.status_code == 202, r.text
    job = wait_for(client, r.headers["location"])
    assert job["state"] == "failed"
    assert job["error"]["type"] == "/problems/domain-error", job["error"]
    assert job["error"]["field"] == "body.refine.horizon_s"
    assert "needs [min, max]" in job["error"]["detail"]


def test_gains_csv_of_a_refinement_without_gains_says_why(client: TestClient) -> None:
    # a refinement asked without its gains keeps none: the export answers 409 with the
    # reason rather than a file of headers only (a law that looks like no feedback)
    body = small_refinement()
    body["tracking"] = {"include_gains": False}
    r = client.post("/v1/refinements", json=body, params={"wait": 50})
    job = wait_for(client, r.headers["location"])
    assert job["state"] == "succeeded", job
    assert job["result"]["tracking"]["gains"] == []
    e = client.get(f"{r.headers['location']}/gains.csv")
    assert e.status_code == 409 and e.headers["content-type"] == PROBLEM
    assert "include_gains false" in e.json()["detail"]
    assert e.json()["field"] == "path.job_id"
    # the other exports are unaffected
    assert client.get(f"{r.headers['location']}/controls.csv").status_code == 200


def test_a_refinement_infeasible_only_within_the_margin_names_the_margin() -> None:
    """A 20 m surge on a 10 N coordinate input (m11 = 31.43 kg, no drag) needs at least
    ``2 sqrt(L m11 / F)`` = 15.86 s on the whole bound and 16.72 s on the 9 N that the
    default control_margin 0.1 leaves the plan: at 16.3 s it is infeasible with the
    margin, and the job's error names the margin; with control_margin 0 it solves."""
    from service.tasks import judge_result, run_refinement_task

    body = {
        "vehicle": "remus100-paper",
        "actuators": {"coordinates": [1], "max_controls": [10.0]},
        "fluid": "ideal",
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [20.0, 0.0, 10.0]},
        "limits": {"max_speed_mps": 5.0, "max_angular_rate_radps": 1.0},
        "refine": {"intervals": 20, "horizon_s": 16.3, "warm_start": "none"},
        "tracking": {"include_gains": False},
    }
    result = run_refinement_task(body)
    assert result["status"] == "infeasible", result["notes"]
    error = judge_result("refinement", result)
    assert error is not None and error["type"] == "/problems/refinement-infeasible"
    assert error["field"] == "body.refine.control_margin"
    assert "infeasible within 90% of the bounds" in error["detail"]
    body["refine"]["control_margin"] = 0.0
    whole = run_refinement_task(body)
    assert whole["status"] == "solved", whole["notes"]
    assert judge_result("refinement", whole) is None
