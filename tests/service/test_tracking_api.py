"""The tracking feedback at the API: the law and gains in plan responses, the flag that
drops the gains, gains.csv read back by the csv module, the closed-loop figure, bad
weights named, and the CLI printing the API's JSON."""

from __future__ import annotations

import copy
import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.cli import main
from service.schemas.plans import PlanRequest, PlanResponse


def straight() -> dict[str, Any]:
    body = copy.deepcopy(PlanRequest.model_config["json_schema_extra"]["examples"][0])
    body["actuators"] = {"preset": "torpedo-surge-rudder", "max_controls": [20, 10]}
    body["goal"] = {"position": [20.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}
    return body


def test_a_plan_carries_its_feedback_law(client: TestClient) -> None:
    r = client.post("/v1/plans", json=straight())
    assert r.status_code == 200, r.text
    plan = r.json()
    PlanResponse.model_validate(plan)
    tracking = plan["tracking"]
    gains = np.asarray(tracking["gains"])
    assert gains.shape == (len(tracking["t_s"]), 2, 12)
    assert np.all(np.diff(tracking["t_s"]) > 0) and tracking["t_s"][0] == 0.0
    assert tracking["max_controls"] == [20.0, 10.0]
    assert tracking["hold_controls"] == [0.0, 0.0]  # neutrally buoyant, C_G = C_B
    assert "clip(u_r - K(t) e" in tracking["law"]
    closed = plan["verification"]["closed_loop"]
    assert closed["flown"] and closed["uncontrolled_dimension"] == 6
    assert closed["robust"] is True  # every disturbed case ends within 1 m
    assert len(closed["nominal_position"]) == len(plan["samples"]["t_s"])
    # the straight run of REMUS is open-loop unstable (Munk), measured 2.7 /s at 2 m/s
    assert closed["open_loop_growth_per_s"] > 1.0


def test_without_disturbed_cases_robustness_is_not_known(client: TestClient) -> None:
    body = straight()
    body["tracking"] = {"disturbances": False}
    closed = client.post("/v1/plans", json=body).json()["verification"]["closed_loop"]
    assert [c["name"] for c in closed["cases"]] == ["nominal"]
    assert closed["flown"] and closed["robust"] is None


def test_include_gains_false_drops_only_the_gains(client: TestClient) -> None:
    body = straight()
    body["tracking"] = {"include_gains": False}
    plan = client.post("/v1/plans", json=body).json()
    assert plan["tracking"]["gains"] == [] and plan["tracking"]["t_s"]
    assert plan["verification"]["closed_loop"]["flown"]


def test_gains_csv_is_the_responses_gains(client: TestClient) -> None:
    body = straight()
    plan = client.post("/v1/plans", json=body).json()
    r = client.post("/v1/exports/plans/gains.csv", json=body)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    header, rows = rows[0], rows[1:]
    assert header[:3] == ["t_s", "input", "unit"] and header[3] == "K_x_per_m"
    assert len(header) == 15
    gains = np.asarray(plan["tracking"]["gains"])
    assert len(rows) == gains.shape[0] * gains.shape[1]
    for k, row in enumerate(rows):
        g, a = divmod(k, 2)
        assert float(row[0]) == plan["tracking"]["t_s"][g]
        assert row[1] == ["T1", "T5"][a] and row[2] == "N"
        np.testing.assert_array_equal([float(v) for v in row[3:]], gains[g, a])


def test_gains_csv_carries_the_gains_even_when_the_body_drops_them(client: TestClient) -> None:
    # the file is the request for the gains; it was a file of headers only
    body = straight()
    full = list(csv.reader(io.StringIO(client.post("/v1/exports/plans/gains.csv", json=body).text)))
    body["tracking"] = {"include_gains": False}
    r = client.post("/v1/exports/plans/gains.csv", json=body)
    assert r.status_code == 200, r.text
    dropped = list(csv.reader(io.StringIO(r.text)))
    assert len(dropped) > 1 and dropped == full


def test_the_figure_draws_the_closed_loop(client: TestClient) -> None:
    r = client.post("/v1/exports/plans/figure.png", json=straight())
    assert r.status_code == 200 and r.content[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("tracking", "field"),
    [
        ({"weights": {"position_m": 0}}, "body.tracking.weights.position_m"),
        ({"goal_tolerance_m": -1}, "body.tracking.goal_tolerance_m"),
        ({"bogus": 1}, "body.tracking.bogus"),
    ],
)
def test_bad_tracking_options_are_named(client: TestClient, tracking: dict, field: str) -> None:
    body = straight()
    body["tracking"] = tracking
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422
    problem = r.json()
    fields = [problem.get("field")] + [e.get("field") for e in problem.get("errors", [])]
    assert field in fields, problem


def test_a_tolerance_too_tight_is_unflyable_with_the_reason(client: TestClient) -> None:
    body = straight()
    body["tracking"] = {"goal_tolerance_m": 1e-9}  # measured end error 5e-5 m
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422
    problem = r.json()
    assert problem["type"] == "/problems/unflyable-plan"
    assert "allowed 1e-09 m" in problem["detail"]
    assert problem["plan"]["segments"] and problem["plan"]["tracking"]["gains"]


def test_the_cli_prints_the_apis_json(
    client: TestClient, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    body = straight()
    api = client.post("/v1/plans", json=body).json()
    path = tmp_path / "request.json"
    path.write_text(json.dumps(body))
    assert main(["plan", str(path)]) == 0
    cli = json.loads(capsys.readouterr().out)
    for key in ("elapsed_s",):
        api.pop(key), cli.pop(key)
    for doc in (api, cli):  # timings differ from run to run
        doc["verification"]["closed_loop"].pop("design_s")
        doc["verification"]["closed_loop"].pop("simulation_s")
        doc["verification"]["closed_loop"].pop("margin_s")
    assert cli == api
