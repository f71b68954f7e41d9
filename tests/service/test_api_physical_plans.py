"""``POST /v1/plans`` on the physical REMUS 100 (``remus100``, ``remus100-fins``): a plan
of trims and maneuvers in rpm and degrees, flown in closed loop; and the refusals, each
naming its field, in the problem type of the layer that makes it."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

PROBLEM = "application/problem+json"


@pytest.fixture(autouse=True)
def _shared_library(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    # the library the workers share (built by one, loaded by the other)
    folder = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    monkeypatch.setenv("AUVPLAN_MANEUVER_CACHE_DIR", str(folder))


def body(**fields: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "fluid": "viscous",
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [60.0, 15.0, 10.0], "euler_deg": [0, 0, 0]},
    }
    out.update(fields)
    return out


def test_a_physical_plan_in_rpm_and_degrees(client: TestClient) -> None:
    r = client.post("/v1/plans", json=body())
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["status"] == "planned", plan["reason"]
    assert plan["input_units"] == ["rpm", "deg", "deg"]
    assert plan["tracking"]["units"] == ["rpm", "deg", "deg"]
    kinds = {s["kind"] for s in plan["segments"]}
    assert kinds == {"trim", "maneuver"}
    # the segments tile the plan's time
    segments = plan["segments"]
    assert segments[0]["t_start_s"] == 0.0
    for a, b in zip(segments[:-1], segments[1:], strict=True):
        assert b["t_start_s"] == pytest.approx(a["t_end_s"], abs=1e-9)
    assert segments[-1]["t_end_s"] == pytest.approx(plan["total_duration_s"], abs=1e-9)
    # the feedforward within the 90 % of the bounds a plan may use: 1350 rpm, 18 deg
    controls = np.array(plan["samples"]["controls"])
    assert np.all(controls[:, 0] <= 1350 * (1 + 1e-6)) and np.all(controls[:, 0] > 1000)
    assert np.all(np.abs(controls[:, 1:]) <= 18 * (1 + 1e-6))
    assert np.max(np.abs(controls[:, 1])) > 0.5  # the rudder turns it, in degrees
    trims = [s for s in segments if s["kind"] == "trim"]
    assert all(s["commands"][0] == pytest.approx(1250.0) for s in trims)  # the cruise
    # it ends at the goal, on the straight trim's heading
    end = plan["samples"]["position"][-1]
    assert np.allclose(end, [60.0, 15.0, 10.0], atol=1e-6)
    cases = {c["name"]: c for c in plan["verification"]["closed_loop"]["cases"]}
    assert cases["nominal"]["final_position_error_m"] < 0.01
    assert plan["verification"]["closed_loop"]["robust"] is True


def test_physical_plan_refusals_name_their_field(client: TestClient) -> None:
    cases = [
        # the domain's: a cruise the propeller cannot keep within the margin, one where
        # the fins hold no level run, cruise_rpm where there is no propeller
        (body(cruise_rpm=1500), "/problems/domain-error", "cruise_rpm", "1350 rpm"),
        (body(cruise_rpm=600), "/problems/domain-error", "cruise_rpm", "no level straight run"),
        (
            body(vehicle="remus100-paper", actuators={"preset": "torpedo-surge-rudder"},
                 cruise_rpm=1200),
            "/problems/domain-error", "cruise_rpm", "only for physical actuators",
        ),
        (
            body(vehicle="remus100-paper", actuators={"preset": "torpedo-surge-rudder"}),
            "/problems/domain-error", "limits", "required for a kinematic plan",
        ),
        # the schema's
        (body(cruise_rpm=-5), "/problems/validation-error", "cruise_rpm", "greater than 0"),
        (body(control_margin=0.95), "/problems/validation-error", "control_margin", "0.9"),
    ]  # fmt: skip
    for request, type_, field, words in cases:
        r = client.post("/v1/plans", json=request)
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
        problem = r.json()
        assert problem["type"] == type_, (field, problem)
        assert field in r.text and words in r.text, (field, r.text)


def test_a_physical_survey_over_http_and_its_mission_file(client: TestClient) -> None:
    body = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "area": {"origin_ned": [0.0, 0.0, 10.0], "heading_deg": 0.0, "length_m": 120.0,
                 "width_m": 60.0, "lane_spacing_m": 30.0},
    }  # fmt: skip
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 200, r.text
    survey = r.json()
    assert survey["lane_count"] == 3 and len(survey["legs"]) == 5
    assert survey["needs_refinement"] == [] and survey["not_robust"] == []
    kinds = {s["kind"] for leg in survey["legs"] for s in leg["segments"]}
    assert kinds == {"trim", "maneuver"}
    r = client.post(
        "/v1/exports/surveys/mission.plan?latitude_deg=41.52&longitude_deg=-70.67", json=body
    )
    assert r.status_code == 200, r.text
    assert r.json()["fileType"] == "Plan"
    # refine_turns works on it as on the reduced models (it was refused, 422): each
    # turn-around refined from the lane's trim to the next lane's, warm-started from the
    # library's turn, in rpm and degrees like the rest of the survey
    refined = dict(body, refine_turns={"intervals": 40})
    r = client.post("/v1/missions/survey", json=refined, params={"wait": 120})
    assert r.status_code == 202, r.text
    job = client.get(r.headers["location"], params={"wait": 120}).json()
    assert job["state"] == "succeeded", job
    result = job["result"]
    assert result["refinement"]["status"] in ("refined", "partial"), result["refinement"]
    assert result["refinement"]["failed_legs"] == []
    assert result["needs_refinement"] == []
    for leg in result["legs"][1::2]:
        assert leg["refinement"]["status"] in ("refined", "kept"), leg["refinement"]
        if leg["status"] == "refined":
            cases = {c["name"]: c for c in leg["verification"]["closed_loop"]["cases"]}
            assert cases["nominal"]["final_position_error_m"] < 0.01
            assert leg["tracking"]["units"] == ["rpm", "deg", "deg"]
            rpm = np.asarray(leg["samples"]["controls"])[:, 0]
            assert 900.0 < rpm.min() and rpm.max() < 1500.0  # about the 1250 rpm cruise
    r = client.get(
        f"{r.headers['location']}/mission.plan",
        params={"latitude_deg": 41.52, "longitude_deg": -70.67},
    )
    assert r.status_code == 200, r.text
    assert r.json()["fileType"] == "Plan"
    # limits are a kinematic survey's
    kinematic = dict(body, vehicle="remus100-paper", actuators={"preset": "torpedo-surge-rudder"})
    r = client.post("/v1/missions/survey", json=kinematic)
    assert r.status_code == 422 and "limits" in r.text, r.text
