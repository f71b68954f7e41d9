"""Physical actuators at the API: presets and lists of actuators, the refusal of
constant-field endpoints with the reason, and a refinement flown forward from trim to
trim with its commands in rpm and degrees (through the service's command layer, the
function a refinement job runs)."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.schemas.plans import PlanRequest
from service.schemas.refinements import RefineRequest
from service.usecases.refinement import refinement_problem
from service.usecases.refinement import run as run_refine

PROBLEM = "application/problem+json"


def plan_body(actuators: dict[str, Any]) -> dict[str, Any]:
    body = copy.deepcopy(PlanRequest.model_config["json_schema_extra"]["examples"][0])
    body["vehicle"] = "remus100"
    body["actuators"] = actuators
    return body


def test_plans_and_decoupling_refuse_physical_actuators_with_the_reason(
    client: TestClient,
) -> None:
    for actuators in (
        {"preset": "remus100-fins"},
        {"physical": [{"kind": "propeller"}, {"kind": "rudder", "jammed_deg": 5}]},
    ):
        body = plan_body(actuators)
        body["vehicle"] = "remus100-paper-inertia"
        # plans with physical actuators are made of trims (planning.maneuvers); the
        # reduced vehicle, with C_G at C_B and no lift, has no level straight run to make
        # them from (nothing balances the propeller's roll torque): refused, with why
        r = client.post("/v1/plans", json=body)
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
        assert r.json()["type"] == "/problems/domain-error"
        assert "cruise_rpm" in r.text or "actuators" in r.text, r.text
        assert "no level straight run" in r.text or "no steady turn" in r.text, r.text
        # the decoupling analysis has no trims: its refusal is as before
        r = client.post(
            "/v1/decoupling", json={"vehicle": "remus100-paper-inertia", "actuators": actuators}
        )
        assert r.status_code == 422, r.text
        assert "rest-to-rest" in r.text and "trim_rpm" in r.text
    # the physical vehicle's lift is not in the decoupling analysis: refused, with why
    for path, body in (
        (
            "/v1/decoupling",
            {"vehicle": "remus100", "actuators": {"preset": "torpedo-surge-rudder"}},
        ),
        ("/v1/plans", plan_body({"preset": "torpedo-surge-rudder"})),
    ):
        r = client.post(path, json=body)
        assert r.status_code == 422 and "lift" in r.text, r.text
    # the corrected reduced model is analysed and planned as any reduced vehicle
    body = plan_body({"preset": "torpedo-surge-rudder"})
    body["vehicle"] = "remus100-paper-inertia"
    assert client.post("/v1/plans", json=body).status_code == 200


def test_bad_physical_actuators_name_the_field(client: TestClient) -> None:
    cases = [
        ({"physical": [{"kind": "rudder", "max_rpm": 100}]}, "max_rpm"),
        ({"physical": [{"kind": "thruster"}]}, "position_m"),
        ({"physical": [{"kind": "rudder", "jammed_deg": 30}]}, "jammed_deg"),
        ({"preset": "remus100-rudder-jammed", "parameters": {"rudder_jammed_deg": 45}},
         "rudder_jammed_deg"),
        ({"preset": "remus100-fins", "max_controls": [1, 2, 3]}, "max_controls"),
        ({"preset": "remus100-fins", "physical": [{"kind": "propeller"}]}, "exactly one"),
    ]  # fmt: skip
    for actuators, word in cases:
        r = client.post("/v1/plans", json=plan_body(actuators))
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, (actuators, r.text)
        assert word in r.text, (word, r.text)


def test_a_trim_the_plan_cannot_fly_from_is_a_422_of_the_request(client: TestClient) -> None:
    """The trim is solved when the job is asked for: a trim beyond the plan's bounds (or
    none at that rpm) is refused then, naming refine.trim_rpm, and no job is stored."""
    body = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [0.0, 30.0, 10.0], "euler_deg": [0, 0, 180]},
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 1.0},
        "refine": {"trim_rpm": 1500},
    }
    for rpm, words in ((1500, "beyond the 1350 rpm a plan may use"), (600, "buoyancy")):
        body["refine"]["trim_rpm"] = rpm
        r = client.post("/v1/refinements", json=body)
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
        assert r.json()["type"] == "/problems/domain-error"
        assert "refine.trim_rpm" in r.text and words in r.text, r.text
    assert client.get("/v1/refinements").json() == []


def test_refinement_from_trim_to_trim_reports_rpm_and_degrees() -> None:
    body = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "fluid": "viscous",
        "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
        "goal": {"position": [0.0, 30.0, 10.0], "euler_deg": [0, 0, 180]},
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 1.0},
        "refine": {"intervals": 40, "horizon_s": 40.0, "trim_rpm": 1250, "warm_start": "none"},
    }
    out = run_refine(RefineRequest.model_validate(body))
    assert out.status == "solved", out.notes
    assert out.commands is not None
    assert out.commands.units == ["rpm", "deg", "deg"]
    commanded = np.array(out.commands.commanded)
    # within the plan's share of the bounds, 90 % of 1500 rpm and 20 deg (the default
    # control_margin 0.1 keeps the rest for the feedback)
    assert np.all(commanded[:, 0] <= 1350 * (1 + 1e-6)) and np.all(commanded[:, 0] > 0)
    assert np.all(np.abs(commanded[:, 1:]) <= 18 * (1 + 1e-6))
    assert np.max(np.abs(commanded[:, 1])) > 10  # the rudder turns it (degrees, not rad)
    assert out.commands.effective == out.commands.commanded  # no lag is published
    assert np.min(np.array(out.grid.velocity)[:, 0]) > 0.5  # flown forward
    # a trim at the propeller's limit would leave the feedback no thrust to add on the
    # straight ends: under the default margin it is refused with the bound a plan may
    # use; with control_margin 0 the request is taken
    body["refine"]["trim_rpm"] = 1500
    with pytest.raises(ValueError, match="trim_rpm") as refused:
        refinement_problem(RefineRequest.model_validate(body))
    assert "propeller at 1500 rpm, beyond the 1350 rpm a plan may use" in str(refused.value)
    assert "control_margin 0.1" in str(refused.value)
    whole = {**body, "refine": {**body["refine"], "control_margin": 0.0}}
    problem, _, _, _ = refinement_problem(RefineRequest.model_validate(whole))
    np.testing.assert_allclose(problem.planning_bounds, problem.actuators.max_controls)
    # at 1030 rpm the level trim needs the stern planes beyond their 20 deg stop (-21.1
    # deg): refused even with the whole bound (it used to be taken, and the ends flew
    # commands the fins cannot give)
    beyond = {**body, "refine": {**body["refine"], "trim_rpm": 1030, "control_margin": 0.0}}
    with pytest.raises(ValueError, match="stern_planes at -2[12].[0-9]+ deg, beyond its bound 20"):
        refinement_problem(RefineRequest.model_validate(beyond))
    # a trim the fins cannot hold is an answer with the reason, not a 500
    body["refine"]["trim_rpm"] = 600
    try:
        run_refine(RefineRequest.model_validate(body))
    except ValueError as exc:
        assert "trim_rpm" in str(exc) and "cannot hold the buoyancy" in str(exc)
        assert "left unbalanced: surge" in str(exc)
    else:
        raise AssertionError("a 600 rpm trim should be refused")
    # without a rudder no speed gives a straight run: rolled by the propeller's torque,
    # the positively buoyant vehicle is pushed sideways, and nothing holds the sway
    # force and yaw moment; the reason says that, not the buoyancy
    body["actuators"] = {"preset": "remus100-no-rudder"}
    body["refine"]["trim_rpm"] = 1444
    try:
        run_refine(RefineRequest.model_validate(body))
    except ValueError as exc:
        assert "trim_rpm" in str(exc) and "needs a rudder" in str(exc), str(exc)
        assert "left unbalanced: sway" in str(exc) and "m/s^2" in str(exc)
    else:
        raise AssertionError("a straight run without a rudder should be refused")


def test_physical_presets_are_listed(client: TestClient) -> None:
    sets = {s["name"]: s for s in client.get("/v1/actuator-sets?vehicle=remus100").json()}
    fins = sets["remus100-fins"]
    assert [i["name"] for i in fins["inputs"]] == ["propeller", "rudder", "stern_planes"]
    assert [i["unit"] for i in fins["inputs"]] == ["rad/s", "rad", "rad"]
    assert np.isclose(fins["inputs"][1]["max_control"], np.radians(20))
    jammed = client.get("/v1/actuator-sets/remus100-rudder-jammed?vehicle=remus100").json()
    assert jammed["parameters"] == {"rudder_jammed_deg": 5.0}
    assert [i["name"] for i in jammed["inputs"]] == ["propeller", "stern_planes"]
