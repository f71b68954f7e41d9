"""Plans and surveys through TestClient: the schema examples work as they stand."""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.schemas.plans import PlanRequest, PlanResponse
from service.schemas.survey import SurveyResponse
from service.settings import Settings

PROBLEM = "application/problem+json"


def example(model: Any) -> dict[str, Any]:
    return copy.deepcopy(model.model_config["json_schema_extra"]["examples"][0])


def straight_plan() -> dict[str, Any]:
    body = example(PlanRequest)
    body["goal"] = {"position": [20.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}
    return body


def test_plan_example_reaches_the_goal(client: TestClient) -> None:
    body = example(PlanRequest)
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 200, r.text
    plan = r.json()
    PlanResponse.model_validate(plan)  # the answer is what /openapi.json says it is
    assert plan["status"] == "planned"
    assert plan["input_names"] == ["T1", "T5"]
    samples = plan["samples"]
    assert np.allclose(samples["position"][0], [0, 0, 10])
    assert np.allclose(samples["position"][-1], body["goal"]["position"], atol=1e-4)
    closed = plan["verification"]["closed_loop"]
    assert closed["flown"] and closed["cases"][0]["name"] == "nominal"
    assert closed["cases"][0]["final_position_error_m"] < closed["goal_tolerance_m"]
    box = {f"box_drag_{d:g}_inertia_{i:g}" for d in (0.75, 1.3) for i in (0.92, 1.08)} | {
        "box_drag_1.025_inertia_1"
    }
    assert {c["name"] for c in closed["cases"]} == {
        "nominal",
        "model_error",
        "initial_offset",
    } | box
    # the turn-around is open-loop unstable: the growth rate says so
    assert closed["open_loop_growth_per_s"] > 1.0
    assert len(samples["controls"][0]) == 2
    tracking = plan["tracking"]
    assert np.shape(tracking["gains"]) == (len(tracking["t_s"]), 2, 12)
    assert tracking["error_state"].startswith("e = [R_r^T (p - p_r)")
    metrics = client.get("/metrics").text
    assert 'auvplan_solves_total{kind="plan",status="planned"} 1.0' in metrics


def test_unreachable_goal_is_a_problem_with_the_diagnosis(client: TestClient) -> None:
    body = straight_plan()
    body["actuators"] = {"coordinates": [1]}  # surge only: nothing but straight ahead
    body["goal"] = {"position": [0.0, 10.0, 10.0], "euler_deg": [0, 0, 0]}
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    problem = r.json()
    assert problem["type"] == "/problems/unreachable-goal"
    assert problem["field"] == "body.goal"
    assert problem["plan"]["status"] == "unreachable"
    assert problem["plan"]["unreachable_directions"]


def test_plan_domain_and_schema_errors(client: TestClient) -> None:
    body = straight_plan()
    body["goal"] = {"position": [1, 2, 3], "quaternion": [0, 0, 0, 0]}
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    assert r.json()["field"].startswith("body.goal")
    assert "zero" in r.json()["detail"] and r.json()["type"] == "/problems/domain-error"

    body = straight_plan()
    body["limits"]["max_speed_mps"] = -1
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422
    assert r.json()["field"] == "body.limits.max_speed_mps"

    body = straight_plan()
    body["vehicle"] = {"mass_kg": 30, "metric": [1, 1, 1, 1, 1, 0], "drag": [0] * 6}
    r = client.post("/v1/plans", json=body)  # the schema: a diagonal metric is > 0
    assert r.status_code == 422 and r.json()["field"] == "body.vehicle.metric[5]"
    assert r.json()["type"] == "/problems/validation-error"

    singular = [[float(i == j and i < 5) for j in range(6)] for i in range(6)]
    body["vehicle"] = {"mass_kg": 30, "metric": singular, "drag": [0] * 6}
    r = client.post("/v1/plans", json=body)  # the service: a 6x6 metric is positive definite
    assert r.status_code == 422 and r.json()["field"] == "body.vehicle.metric"
    assert r.json()["type"] == "/problems/domain-error"


def test_samples_are_bounded(settings: Settings) -> None:
    few = settings.model_copy(update={"max_samples": 20})
    with TestClient(create_app(few)) as test_client:
        body = straight_plan()
        body["sample_dt_s"] = 0.001
        r = test_client.post("/v1/plans", json=body)
        # a finer step than max_samples allows is coarsened and reported, not refused
        assert r.status_code == 200, r.text
        plan = r.json()
        total = plan["total_duration_s"]
        assert plan["sample_dt_s"] == pytest.approx(total / (20 - 1), rel=1e-12)
        # the grid, plus the segments' end points
        assert len(plan["samples"]["t_s"]) <= 20 + len(plan["segments"]) + 1
        # the client flies that coarse reference: 20 samples over 15 s are 2.7 cm off at
        # the reference's end (measured 0.027 m) and settle to 6 mm within 2 s at rest
        nominal = plan["verification"]["closed_loop"]["cases"][0]
        assert 0.01 < nominal["end_position_error_m"] < 0.1
        assert nominal["final_position_error_m"] < 0.01


def test_plans_in_solver_processes(settings: Settings) -> None:
    """The production path: plans in a process pool, domain errors carried back."""
    pooled = settings.model_copy(update={"plan_workers": 1})
    with TestClient(create_app(pooled)) as test_client:
        r = test_client.post("/v1/plans", json=straight_plan())
        assert r.status_code == 200 and r.json()["status"] == "planned"
        body = straight_plan()
        body["actuators"] = {"preset": "torpedo-surge-rudder", "parameters": {"bogus": 1.0}}
        r = test_client.post("/v1/plans", json=body)
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
        assert r.json()["field"].startswith("body.actuators")


def test_survey_small_area(client: TestClient) -> None:
    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "area": {
            "origin_ned": [0, 0, 10],
            "heading_deg": 0,
            "length_m": 100,
            "width_m": 20,
            "lane_spacing_m": 20,
        },
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
        "average_speed_mps": 1.5,
    }
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 200, r.text
    survey = r.json()
    SurveyResponse.model_validate(survey)
    assert survey["lane_count"] == 2
    kinds = [leg["kind"] for leg in survey["legs"]]
    assert kinds == ["transect", "turn", "transect"]
    assert survey["legs"][0]["status"] == "planned"


HALF_BOX = {"drag_scale": [0.875, 1.15], "inertia_scale": [0.96, 1.04]}


def test_a_survey_names_its_legs_flown_only_nominally(client: TestClient) -> None:
    # the schema's GeoJSON survey's geometry, 3 lanes: the fastest turn-around is three
    # motions in reverse, flown nominally to 0.4 mm but 20 m and 40 m off with the
    # model error (measured); asked for the fastest plans, the survey lists both turns
    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "area": {
            "origin_ned": [0, 0, 10],
            "length_m": 100,
            "width_m": 2 * 24.1137,
            "lane_spacing_m": 24.1137,
        },
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
        # over half the default uncertainty box (across the whole box no kinematic plan
        # of this turn holds: docs/tracking.md)
        "tracking": {"prefer_robust": False, "uncertainty": HALF_BOX},
    }
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 200, r.text
    fastest = r.json()
    assert fastest["not_robust"] == [1, 3] and fastest["exact"]
    assert any("2 leg(s) flown only nominally" in note for note in fastest["notes"])
    for k in (1, 3):
        leg = fastest["legs"][k]
        assert leg["status"] == "planned" and "not robust" in leg["reason"]
        assert leg["verification"]["closed_loop"]["robust"] is False
    # by default each turn gives way to the fastest plan that holds under every case
    body["tracking"] = {"uncertainty": HALF_BOX}
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 200, r.text
    robust = r.json()
    assert robust["not_robust"] == [] and robust["exact"]
    for k in (1, 3):
        leg, passed = robust["legs"][k], fastest["legs"][k]
        assert leg["verification"]["closed_loop"]["robust"] is True
        assert leg["duration_s"] > passed["duration_s"]
        assert "preferred to 3 faster plan(s)" in leg["reason"]


def test_survey_legs_are_limited(settings: Settings) -> None:
    few = settings.model_copy(update={"max_survey_legs": 3})
    with TestClient(create_app(few)) as test_client:
        body = {
            "actuators": {"preset": "torpedo-surge-rudder"},
            "area": {
                "origin_ned": [0, 0, 10],
                "length_m": 100,
                "width_m": 100,
                "lane_spacing_m": 10,
            },
            "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
        }
        r = test_client.post("/v1/missions/survey", json=body)
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
        assert "exceed the limit of 3" in r.json()["detail"]


def test_plan_exports(client: TestClient) -> None:
    body = straight_plan()
    controls = client.post("/v1/exports/plans/controls.csv", json=body)
    assert controls.status_code == 200 and controls.headers["content-type"].startswith("text/csv")
    assert controls.text.splitlines()[0] == "t_s,T1_N,T5_N"
    samples = client.post("/v1/exports/plans/samples.csv", json=body)
    assert samples.status_code == 200 and "north_m" in samples.text.splitlines()[0]
    last = samples.text.splitlines()[-1].split(",")
    assert float(last[1]) == pytest.approx(20.0, abs=1e-4)  # north of the goal
    png = client.post("/v1/exports/plans/figure.png", json=body)
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    geo = client.post(
        "/v1/exports/plans/path.geojson",
        json=body,
        params={"latitude_deg": 41.5, "longitude_deg": -70.7, "altitude_m": 0},
    )
    assert geo.status_code == 200 and geo.headers["content-type"] == "application/geo+json"
    path = geo.json()["features"][0]
    line = path["geometry"]["coordinates"]
    assert len(line[0]) == 2  # no ellipsoidal height: the depth is a property
    assert path["properties"]["depths_m"][0] == pytest.approx(10.0)  # 10 m deep
    assert line[-1][1] > line[0][1]  # north
    bad = client.post(
        "/v1/exports/plans/path.geojson", json=body, params={"latitude_deg": 91, "longitude_deg": 0}
    )
    assert bad.status_code == 422 and bad.json()["field"] == "query.latitude_deg"


def test_a_tiny_survey_speed_is_refused_not_a_500(client: TestClient) -> None:
    """Found by schemathesis: an absurdly small transect speed made the survey planner
    divide into NaN.  The schema now refuses speeds below 1 mm/s, naming the field."""
    body = {
        "actuators": {"preset": "torpedo-surge-rudder"},
        "area": {"origin_ned": [0, 0, 10], "length_m": 100, "width_m": 20, "lane_spacing_m": 20},
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
        "average_speed_mps": 1e-308,
    }
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == PROBLEM
    assert "average_speed_mps" in r.text


@pytest.mark.parametrize(
    "area",
    [
        # schemathesis's case: the IMC corner with a 5e-324 m lane spacing (OverflowError:
        # an infinite lane count)
        {
            "corner": {"latitude_deg": 0.0, "longitude_deg": 0.0},
            "bearing_deg": 0.0,
            "length_m": 100.0,
            "width_m": 202.5,
            "lane_spacing_m": 5e-324,
            "depth_m": 10.0,
        },
        # the rectangle in local NED
        {"origin_ned": [0, 0, 10], "length_m": 100, "width_m": 20, "lane_spacing_m": 5e-324},
    ],
)
def test_a_vanishing_lane_spacing_is_refused_naming_it(
    client: TestClient, area: dict[str, object]
) -> None:
    body = {
        "actuators": {"preset": "torpedo-surge-rudder"},
        "area": area,
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    }
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == PROBLEM
    problem = r.json()
    assert "lane_spacing_m" in json.dumps(problem) and "solve-failed" not in problem["type"]


@pytest.mark.parametrize(
    ("field", "area"),
    [
        # schemathesis's case: a 4e307 m wide area made a turn-around's time scaling
        # overflow (LinAlgError, answered as a failed solve)
        ("width_m", {"origin_ned": [0, 0, 10], "length_m": 100, "width_m": 4.2e307}),
        ("origin_ned", {"origin_ned": [0, -1.1e155, 10], "length_m": 100, "width_m": 20}),
        ("length_m", {"origin_ned": [0, 0, 10], "length_m": 3.7e16, "width_m": 20}),
    ],
)
def test_an_area_beyond_the_operating_area_is_refused_naming_the_field(
    client: TestClient, field: str, area: dict[str, object]
) -> None:
    body = {
        "actuators": {"preset": "torpedo-surge-rudder"},
        "area": {**area, "lane_spacing_m": 20},
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    }
    for path in ("/v1/missions/survey", "/v1/exports/surveys/path.geojson"):
        r = client.post(path, json=body)
        assert r.status_code == 422, r.text
        assert r.headers["content-type"] == PROBLEM
        problem = json.dumps(r.json())
        assert field in problem and "1000000" in problem and "solve-failed" not in problem


def test_repeated_plans_come_from_the_cache(client: TestClient) -> None:
    body = straight_plan()
    first = client.post("/v1/plans", json=body)
    second = client.post("/v1/plans", json=body)
    assert first.status_code == second.status_code == 200
    assert first.json() == second.json()
    body["goal"]["position"][0] = 21.0  # another request: solved afresh
    third = client.post("/v1/plans", json=body)
    assert third.json()["samples"]["position"][-1][0] == pytest.approx(21.0, abs=1e-4)
    metrics = client.get("/metrics").text
    assert 'auvplan_solves_total{kind="plan",status="cached"} 1.0' in metrics
    assert 'auvplan_solves_total{kind="plan",status="planned"} 2.0' in metrics


@pytest.mark.parametrize(
    ("fluid", "breakdown"), [("ideal", "non-finite gains"), ("viscous", "LinAlgError")]
)
def test_a_plan_whose_gains_cannot_be_designed_is_unflyable_with_the_reason(
    client: TestClient, fluid: str, breakdown: str
) -> None:
    # schemathesis (seed 53), its numbers as it sent them: a metric spread over twelve
    # decades (0.001 to 9e8) and C_G 1000 m from C_B; the Riccati sweep breaks down:
    # non-finite gains (which the closed loop then reported as a CVODES failure), or a
    # step singular to working precision (which was a 422 "solve failed").  Either is an
    # answer about the plan, 422 unflyable with the reason, not a failed solve
    body = {
        "vehicle": {
            "name": "extreme",
            "mass_kg": 2.00001,
            "buoyancy_n": 5.960464477539063e-08,
            "cg_m": [-1.401298464324817e-45, -999.9999999999999, -993.8255874865764],
            "cb_m": [-224.34495841571845, 721.2815272026191, 167.92888261575695],
            "metric": [
                408413727.82018465,
                771670392.6591933,
                902769530.2026122,
                0.0010000000000000002,
                709373509.8817818,
                477467521.01964587,
            ],
            "drag": [
                979657872.5011467,
                841831241.2536744,
                343730735.5622124,
                5.960464477539063e-08,
                499654951.87040174,
                694725250.444769,
            ],
        },
        "actuators": {
            "fields": [
                [
                    79450.99445372098,
                    -76816.73148368008,
                    -20241.31151743955,
                    79266.64870459796,
                    599286.9329147267,
                    -171246.45283326937,
                ],
                [
                    -1e-05,
                    -1.9,
                    53889.27459148737,
                    -0.99999,
                    181088.0689122707,
                    -1.6449414362926962e-280,
                ],
                [
                    -767901.3300936432,
                    -954546.5623512946,
                    -511838.39781450655,
                    -994811.4379518928,
                    -1.1143751465178689e-190,
                    477473.305622197,
                ],
                [
                    6.749531917879267e-200,
                    1.1125369292536007e-308,
                    2.2250738585072014e-308,
                    2.2394481152368033e-300,
                    382673.54540854925,
                    644329.7109520815,
                ],
                [
                    -848800.2627472597,
                    -5.2911805884669976e-21,
                    743655.2386330315,
                    -3867.0022748810006,
                    40631.63414942101,
                    501393.14586187084,
                ],
                [
                    -103685.83104507474,
                    876476.0762878985,
                    -316981.3846500346,
                    860585.3982139879,
                    2.225073858507203e-309,
                    -1.401298464324817e-45,
                ],
            ]
        },
        "fluid": fluid,
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [20.0, 0.0, 10.0]},
        "limits": {"max_speed_mps": 1.0, "max_angular_rate_radps": 0.5},
    }
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422, r.text
    problem = r.json()
    assert problem["type"] == "/problems/unflyable-plan"
    assert "no tracking feedback could be designed" in problem["detail"]
    assert breakdown in problem["detail"]
    assert problem["plan"]["tracking"] is None
