"""``POST /v1/trims`` and ``GET /v1/vehicles/{name}/envelope`` through the app.

The answers are checked against the model solved directly (``models.trims``) and
against the motion they state: the radius is the horizontal speed over the turn rate,
the depth rate the down component of ``R nu``; an infeasible trim names the command
and its bound; every bad input is a 422 problem naming the field.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.dynamics import DynamicsModel
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import quaternion_to_rotation
from models.trims import solve_trim

PROBLEM = "application/problem+json"


def body(**fields: Any) -> dict[str, Any]:
    return {"vehicle": "remus100", "actuators": {"preset": "remus100-fins"}, **fields}


def problem_field(response: Any) -> str:
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == PROBLEM
    doc = response.json()
    if doc.get("field"):
        return str(doc["field"])
    return ",".join(e["path"] for e in doc.get("errors", []))


def test_a_helix_answered_as_the_model_solves_it(client: TestClient) -> None:
    r = client.post("/v1/trims", json=body(rpm=1300, turn_rate_deg_s=-6.0, depth_rate_mps=-0.2))
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] == "trimmed" and out["reason"] == ""
    # measured: residual 2.4e-16 (the solver's contract 1e-10), the turn and depth rates
    # exact, R nu 2.2e-16 m/s, the radius 1.1e-16 relative; bounds about 10x
    assert out["residual"] <= 1e-10
    assert out["turn_rate_deg_s"] == pytest.approx(-6.0, abs=1e-13)
    assert out["depth_rate_mps"] == pytest.approx(-0.2, abs=1e-15)
    state = np.array(out["state"])
    velocity = quaternion_to_rotation(state[3:7]) @ state[7:10]
    assert out["velocity_ned_mps"] == pytest.approx(list(velocity), abs=2e-15)
    assert out["radius_m"] == pytest.approx(np.hypot(*velocity[:2]) / math.radians(6.0), rel=1e-14)
    names = [c["name"] for c in out["commands"]]
    assert names == ["propeller", "rudder", "stern_planes"]
    units = [c["unit"] for c in out["commands"]]
    assert units == ["rpm", "deg", "deg"]
    propeller = out["commands"][0]
    assert propeller["value"] == pytest.approx(1300.0) and propeller["given"]
    assert propeller["margin_fraction"] == pytest.approx(1 - 1300 / 1500)
    assert len(out["eigenvalues"]) == 8
    # the same trim solved directly
    v = remus100_vehicle()
    direct = solve_trim(
        DynamicsModel(v, remus100_actuators("remus100-fins", v)),
        1300.0,
        turn_rate_rad_s=math.radians(-6.0),
        depth_rate_mps=-0.2,
    )
    assert out["velocity"] == pytest.approx(list(direct.state[7:13]), abs=1e-12)


def test_the_trials_turn_with_the_trials_ballast(client: TestClient) -> None:
    vehicle = {"preset": "remus100", "parameters": {"net_buoyancy_n": 2.26}}
    r = client.post("/v1/trims", json=body(vehicle=vehicle, rpm=1500, rudder_deg=-4.0))
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] == "trimmed"
    assert 8.5 <= out["turn_rate_deg_s"] <= 9.8  # Prestero's trials: 9.0 to 9.3 deg/s
    rudder = out["commands"][1]
    assert rudder["value"] == -4.0 and rudder["given"]
    # the ballast changes the stern planes' trim: 7 N needs more of them
    heavy = client.post("/v1/trims", json=body(rpm=1500, rudder_deg=-4.0)).json()
    assert abs(heavy["commands"][2]["value"]) > abs(out["commands"][2]["value"]) + 3.0


def test_an_infeasible_trim_names_its_command(client: TestClient) -> None:
    r = client.post("/v1/trims", json=body(rpm=1500, turn_rate_deg_s=16.0))
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] == "infeasible"
    assert out["reason"].startswith("rudder at") and "bound 20 deg" in out["reason"]
    rudder = out["commands"][1]
    assert rudder["margin"] < 0 and rudder["margin_fraction"] < 0


@pytest.mark.parametrize(
    ("request_", "field"),
    [
        (body(rpm=1200, turn_rate_deg_s=3.0, rudder_deg=2.0), "body.rudder_deg"),
        (body(vehicle="remus100-paper", rpm=1200), "body.vehicle"),
        (body(rpm=2000), "body.rpm"),
        (body(rpm=-5), "body.rpm"),
        (body(rpm=1200, fluid="ideal"), "body.fluid"),
        (body(actuators={"preset": "torpedo-surge-rudder"}, rpm=1200), "body.actuators"),
        (
            body(actuators={"preset": "remus100-no-rudder"}, rpm=1200, rudder_deg=3),
            "body.rudder_deg",
        ),
        (body(rpm=1200, depth_rate_mps=float("nan")), "body.depth_rate_mps"),
        (
            body(vehicle={"preset": "remus100", "parameters": {"net_buoyancy_n": 80}}, rpm=1200),
            "body.vehicle.parameters.net_buoyancy_n",
        ),
        (
            body(
                vehicle={"preset": "remus100-paper", "parameters": {"net_buoyancy_n": 1}}, rpm=1200
            ),
            "body.vehicle.parameters",
        ),
        (body(rpm=1200, turn=3), "body.turn"),
    ],
)
def test_bad_inputs_are_422_naming_the_field(
    client: TestClient, request_: dict[str, Any], field: str
) -> None:
    if request_.get("depth_rate_mps") != request_.get("depth_rate_mps"):  # NaN: not JSON
        r = client.post(
            "/v1/trims",
            content=b'{"vehicle": "remus100", "actuators": {"preset": "remus100-fins"}, '
            b'"rpm": 1200, "depth_rate_mps": NaN}',
            headers={"content-type": "application/json"},
        )
    else:
        r = client.post("/v1/trims", json=request_)
    assert field in problem_field(r), r.text


def test_envelope_of_the_fins(client: TestClient) -> None:
    r = client.get("/v1/vehicles/remus100/envelope", params={"actuators": "remus100-fins"})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["control_margin"] == 0.1
    points = {p["rpm"]: p for p in out["points"]}
    assert min(points) == 500.0 and max(points) == 1350.0  # 1500 rpm less the margin
    # 7 N of buoyancy: no level run within 18 deg of stern planes at 1000 rpm and below
    assert points[1000.0]["level_status"] == "infeasible" and points[1000.0]["note"]
    top = points[1350.0]
    assert top["level_status"] == "trimmed"
    assert 4.0 < top["least_radius_starboard_m"] < 8.0  # measured 5.48 m
    assert top["max_dive_rate_mps"] > 0 and top["max_climb_rate_mps"] > 0
    # each entry is a trim of POST /v1/trims within the margin
    rate = top["max_turn_rate_starboard_deg_s"]
    assert rate > 0 > top["max_turn_rate_port_deg_s"]
    trim = client.post("/v1/trims", json=body(rpm=1350, turn_rate_deg_s=rate)).json()
    assert trim["status"] == "trimmed"
    assert min(c["margin_fraction"] for c in trim["commands"]) >= 0.1 - 1e-6
    assert trim["radius_m"] == pytest.approx(top["least_radius_starboard_m"], rel=1e-6)


def test_envelope_refusals(client: TestClient) -> None:
    r = client.get("/v1/vehicles/no-such/envelope")
    assert r.status_code == 404
    assert "path.name" in problem_field(client.get("/v1/vehicles/remus100-paper/envelope"))
    r = client.get("/v1/vehicles/remus100/envelope", params={"actuators": "torpedo-surge-rudder"})
    assert "query.actuators" in problem_field(r)
    r = client.get("/v1/vehicles/remus100/envelope", params={"control_margin": 2})
    assert "control_margin" in problem_field(r)
    r = client.get("/v1/vehicles/remus100-paper/envelope", params={"net_buoyancy_n": 2})
    assert "query.net_buoyancy_n" in problem_field(r)


def test_a_preset_with_parameters_round_trips_through_the_schema() -> None:
    """The request is dumped to JSON for the solver processes and the caches: the vehicle's
    preset form must serialise as itself (a callable discriminator sees the model then;
    it used to be taken for VehicleParameters, with a serializer warning)."""
    import warnings

    from service.schemas.trims import TrimRequest

    body_ = body(vehicle={"preset": "remus100", "parameters": {"net_buoyancy_n": 2.26}}, rpm=1200)
    request = TrimRequest.model_validate(body_)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dumped = request.model_dump(mode="json")
    assert dumped["vehicle"] == {"preset": "remus100", "parameters": {"net_buoyancy_n": 2.26}}
    assert TrimRequest.model_validate(dumped) == request
