"""Health, metrics, presets, connection, decoupling, errors and limits, through TestClient."""

from __future__ import annotations

import json

import numpy as np
from fastapi.testclient import TestClient

from models.connection import christoffel_table
from models.vehicle import remus100_paper
from service.app import create_app
from service.settings import Settings

PROBLEM = "application/problem+json"


def test_healthz_readyz_and_request_id(client: TestClient) -> None:
    r = client.get("/healthz", headers={"X-Request-ID": "abc-123"})
    assert r.status_code == 200 and r.json() == {"status": "ok"}
    assert r.headers["x-request-id"] == "abc-123"
    generated = client.get("/healthz", headers={"X-Request-ID": "bad id with spaces"})
    assert generated.headers["x-request-id"] != "bad id with spaces"
    ready = client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json()["status"] == "ready" and ready.json()["solver_processes"] == 1


def test_readyz_is_503_without_the_job_store(settings: Settings) -> None:
    app = create_app(settings)
    test_client = TestClient(app)  # no lifespan: the store never opened
    r = test_client.get("/readyz")
    assert r.status_code == 503 and r.json()["status"] == "starting"


def test_metrics_in_prometheus_text(client: TestClient) -> None:
    client.get("/healthz")
    client.get("/v1/vehicles/nope")
    r = client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    text = r.text
    assert 'auvplan_http_requests_total{method="GET",route="/healthz",status="200"}' in text
    assert 'route="/v1/vehicles/{name}",status="404"' in text
    assert "auvplan_http_request_duration_seconds_bucket" in text
    assert 'auvplan_jobs{state="queued"} 0.0' in text
    assert 'auvplan_jobs{state="running"} 0.0' in text


def test_vehicles(client: TestClient) -> None:
    r = client.get("/v1/vehicles")
    assert r.status_code == 200
    names = [v["name"] for v in r.json()]
    assert "remus100-paper" in names and "remus100-righting" in names
    remus = client.get("/v1/vehicles/remus100-paper").json()
    assert np.allclose(np.diag(remus["metric"]), [31.43, 66.0, 66.0, 0.0704, 4.88, 4.88])
    assert remus["drag"] == [3.9, 131.0, 131.0, 0.13, 188.0, 94.0]
    assert remus["has_restoring_forces"] is False
    righting = client.get("/v1/vehicles/remus100-righting").json()
    assert righting["cg_m"] == [0.0, 0.0, 0.02] and righting["has_restoring_forces"] is True
    missing = client.get("/v1/vehicles/nautilus")
    assert missing.status_code == 404 and missing.headers["content-type"] == PROBLEM
    assert "remus100-paper" in missing.json()["detail"]


def test_actuator_sets(client: TestClient) -> None:
    r = client.get("/v1/actuator-sets")
    assert r.status_code == 200
    sets = {s["name"]: s for s in r.json()}
    rudder = sets["torpedo-surge-rudder"]
    assert [i["name"] for i in rudder["inputs"]] == ["T1", "T5"]
    # T1 is a unit surge force: its field is G^-1 e_1 = (1/m1, 0, ...)
    assert np.allclose(rudder["inputs"][0]["field"], [1 / 31.43, 0, 0, 0, 0, 0])
    assert np.allclose(rudder["inputs"][0]["wrench"], [1, 0, 0, 0, 0, 0])
    assert rudder["spec"]["preset"] == "torpedo-surge-rudder"
    assert len(sets["coordinates"]["inputs"]) == 6
    one = client.get("/v1/actuator-sets/torpedo-surge-pitch-yaw?vehicle=remus100-righting")
    assert one.status_code == 200 and one.json()["vehicle"] == "remus100-righting"
    assert client.get("/v1/actuator-sets/none").status_code == 404
    assert client.get("/v1/actuator-sets?vehicle=none").status_code == 404


def test_connection_tables_match_the_library(client: TestClient) -> None:
    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "drag_signs": [1, 1, 1, 1, 1, 1],
    }
    r = client.post("/v1/connection", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert np.allclose(out["standard"], christoffel_table(remus100_paper().metric))
    assert out["input_names"] == ["T1", "T5"]
    assert np.asarray(out["inputs"]).shape == (2, 2, 6)
    assert np.asarray(out["drag"]).shape == (6, 6, 6)
    # drag tensor: Delta(X_1, X_1) = +D_1/G_11 X_1 (what the controls supply)
    assert np.isclose(out["drag"][0][0][0], 3.9 / 31.43)
    assert all(np.abs(e["value"]).max() > 0 for e in out["nonzero"])


def test_decoupling(client: TestClient) -> None:
    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "candidates": [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]],
    }
    r = client.post("/v1/decoupling", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["input_names"] == ["T1", "T5"]
    assert out["candidates"][0]["decoupling"] is True  # pure surge
    assert out["candidates"][1]["in_span"] is False
    assert out["families"]
    metrics = client.get("/metrics").text
    assert 'auvplan_solves_total{kind="decoupling",status="succeeded"} 1.0' in metrics


def test_schema_errors_name_the_bad_field(client: TestClient) -> None:
    body = {
        "vehicle": "remus100-paper",
        "actuators": {"coordinates": [1, 5, 6]},
        "candidates": [[1, 0, 0]],
    }
    r = client.post("/v1/decoupling", json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    problem = r.json()
    assert problem["field"] == "body.candidates[0]"
    assert problem["errors"][0]["loc"] == ["body", "candidates", 0]
    assert "body.candidates[0]" in problem["detail"]
    assert problem["request_id"] == r.headers["x-request-id"]

    nan = client.post(
        "/v1/decoupling",
        content=b'{"actuators": {"coordinates": [1]}, "candidates": [[NaN, 0, 0, 0, 0, 0]]}',
        headers={"content-type": "application/json"},
    )
    assert nan.status_code == 422
    assert nan.json()["errors"][0]["path"].startswith("body.candidates[0]")

    not_json = client.post(
        "/v1/decoupling", content=b"{", headers={"content-type": "application/json"}
    )
    assert not_json.status_code == 422 and not_json.headers["content-type"] == PROBLEM


def test_domain_errors_are_problem_documents(client: TestClient) -> None:
    # a 6x6 metric: the schema cannot say "positive definite" (a diagonal must be > 0)
    metric = [[float(i == j) * (-1.0 if i == 5 else 1.0) for j in range(6)] for i in range(6)]
    indefinite = {"mass_kg": 1, "metric": metric, "drag": [0] * 6}
    r = client.post("/v1/connection", json={"vehicle": indefinite})
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    problem = r.json()
    assert problem["type"] == "/problems/domain-error"
    assert problem["field"] == "body.vehicle.metric"
    assert "positive definite" in problem["detail"]

    dependent = {"fields": [[1, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 0]]}
    r = client.post("/v1/decoupling", json={"actuators": dependent})
    assert r.status_code == 422 and "independent" in r.json()["detail"]

    unknown = client.post("/v1/connection", json={"vehicle": "nautilus"})
    assert unknown.status_code == 422 and unknown.json()["field"] == "body.vehicle"


def test_body_size_limit(settings: Settings) -> None:
    small = settings.model_copy(update={"max_body_bytes": 2048})
    with TestClient(create_app(small)) as test_client:
        big = json.dumps({"actuators": {"coordinates": [1]}, "candidates": [[0.5] * 6] * 100})
        assert len(big) > 2048
        r = test_client.post(
            "/v1/decoupling", content=big, headers={"content-type": "application/json"}
        )
        assert r.status_code == 413 and r.headers["content-type"] == PROBLEM
        assert "2048" in r.json()["detail"]

        def chunks():  # no Content-Length: the limit still holds
            for _ in range(10):
                yield b" " * 500

        r = test_client.post(
            "/v1/decoupling", content=chunks(), headers={"content-type": "application/json"}
        )
        assert r.status_code == 413


def test_unknown_routes_and_methods_are_problems(client: TestClient) -> None:
    r = client.get("/v1/nothing")
    assert r.status_code == 404 and r.headers["content-type"] == PROBLEM
    r = client.delete("/v1/vehicles")
    assert r.status_code == 405 and r.headers["content-type"] == PROBLEM


def test_offline_docs_pages_use_local_assets(client: TestClient) -> None:
    docs = client.get("/docs")
    assert docs.status_code == 200
    assert "/static/docs/swagger-ui-bundle.js" in docs.text and "cdn" not in docs.text.lower()
    redoc = client.get("/redoc")
    assert redoc.status_code == 200
    assert "/static/docs/redoc.standalone.js" in redoc.text and "cdn" not in redoc.text.lower()
    assert "fonts.googleapis" not in redoc.text
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css", "redoc.standalone.js"):
        r = client.get(f"/static/docs/{asset}")
        assert r.status_code == 200 and len(r.content) > 100_000
    spec = client.get("/openapi.json").json()
    assert "/v1/decoupling" in spec["paths"]
    assert "Problem" in spec["components"]["schemas"]


def test_physical_remus100_gives_every_coefficient_with_its_source(client: TestClient) -> None:
    remus = client.get("/v1/vehicles/remus100")
    assert remus.status_code == 200
    body = remus.json()
    coefficients = {c["symbol"]: c for c in body["coefficients"]}
    for symbol in ("Y_uv", "Y_ur", "N_uv", "N_ur", "Z_uw", "Z_uq", "M_uw", "M_uq", "X_ud",
                   "Y_rd", "Y_uudr", "M_uuds", "X_prop", "K_prop", "I_yy", "z_g", "B"):  # fmt: skip
        assert symbol in coefficients and coefficients[symbol]["source"], symbol
    assert coefficients["M_uw"]["value"] == 24.0 and "34.57" in coefficients["M_uw"]["source"]
    # the lift tensor holds the combined value less the Munk moment
    lift = {(e["component"], e["first"], e["second"]): e["value"] for e in body["lift"]}
    assert np.isclose(lift[("M", "u", "w")], 24.0 - 34.57)
    # the metric is the rigid body plus the full added mass, off-diagonal terms included
    G = np.array(body["metric"])
    assert np.isclose(G[4, 4], 3.45 + 4.88) and np.isclose(G[1, 5], -1.93)
    assert np.isclose(G[0, 4], body["mass_kg"] * 0.0196)
    assert body["buoyancy_n"] > body["weight_n"]
    paper = client.get("/v1/vehicles/remus100-paper-inertia").json()
    assert np.allclose(np.diag(paper["metric"])[3:], [0.0704 + 0.177, 4.88 + 3.45, 4.88 + 3.45])
