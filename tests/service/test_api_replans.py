"""``POST /v1/replans`` over HTTP (the app in-process, the solves in its threads as the
other API tests run them): a moving start, the crippled set's answer, the reduced
models' stop, and the refusals naming their field.

- Rudder jammed at +5 deg, from the cruise state (the working vehicle's straight run at
  1250 rpm, its stern planes in effect), goal 200 m ahead and 50 m aside, heading free:
  200 ``unreachable`` with the reason, the analysis (the jam, straight runs lost, the
  loiter's radius within 1e-9 of ``POST /v1/trims``'s trim of the same set) and the
  three alternatives; the samples start at the given state and are the loiter flown in
  closed loop (nominal flight within 0.05 m).
- Every actuator working from the same state: ``planned``, its first sample the given
  state, its nominal closed loop flown.
- A reduced model from 1 m/s of surge: ``planned`` with the stop, whose controls at
  ``t = 0`` hold the start's motion (``s'' alpha + s'^2 beta`` against the samples).
- Refusals: commands of the wrong number, beyond a bound, for a reduced model; a
  velocity that is not six numbers; a turn asked of the jammed set's trim.
- ``POST /v1/plans`` with a moving start is the re-plan answered as a plan, and the plan
  exports give its files (samples.csv's first row the given state; path.kml).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.trims import solve_trim

PROBLEM = "application/problem+json"


@pytest.fixture(autouse=True)
def _shared_library(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    folder = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    monkeypatch.setenv("AUVPLAN_MANEUVER_CACHE_DIR", str(folder))


@pytest.fixture(scope="module")
def cruise() -> dict[str, Any]:
    v = remus100_vehicle()
    trim = solve_trim(Plant(v, remus100_actuators("remus100-fins", v)).dynamics, 1250.0)
    return {
        "position": [0.0, 0.0, 10.0],
        "euler_deg": [math.degrees(trim.roll_rad), math.degrees(trim.pitch_rad), 0.0],
        "velocity": [float(x) for x in trim.state[7:13]],
        "commands": [float(c) for c in trim.api_commands],  # propeller, rudder, stern
    }


def jammed_body(cruise: dict[str, Any], jam_deg: float = 5.0) -> dict[str, Any]:
    start = dict(cruise)
    start["commands"] = [cruise["commands"][0], cruise["commands"][2]]  # no rudder command
    return {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-rudder-jammed",
                      "parameters": {"rudder_jammed_deg": jam_deg}},
        "start": start,
        "goal": {"position": [200.0, 50.0, 10.0]},
    }  # fmt: skip


def _starts_at(answer: dict[str, Any], start: dict[str, Any]) -> None:
    samples = answer["samples"]
    assert np.allclose(samples["position"][0], start["position"], atol=1e-9)
    assert np.allclose(samples["velocity"][0], start["velocity"], atol=1e-9)


def test_a_jammed_rudder_answers_what_remains(client: TestClient, cruise) -> None:
    body = jammed_body(cruise)
    r = client.post("/v1/replans", json=body)
    assert r.status_code == 200, r.text
    answer = r.json()
    assert answer["status"] == "unreachable" and answer["heading_free"]
    assert "loiter circle" in answer["reason"]
    analysis = answer["analysis"]
    assert analysis["failures"] == ["rudder jammed at +5 deg"]
    assert "straight runs" in analysis["lost"]
    loiter = next(t for t in analysis["trims"] if t["name"] == "loiter")
    trim = client.post("/v1/trims", json={"vehicle": "remus100", "actuators": body["actuators"],
                                          "rpm": 1250.0})  # fmt: skip
    assert trim.status_code == 200, trim.text
    assert loiter["radius_m"] == pytest.approx(trim.json()["radius_m"], rel=1e-9)
    assert loiter["turn_rate_deg_s"] < 0  # +5 deg turns to port: Prestero's sign
    kinds = {a["kind"]: a for a in answer["alternatives"]}
    assert set(kinds) == {"loiter", "nearest", "surface"}
    assert kinds["surface"]["depth_rate_mps"] < 0 and kinds["loiter"]["flown"] is True
    _starts_at(answer, body["start"])
    nominal = answer["verification"]["closed_loop"]["cases"][0]
    assert nominal["name"] == "nominal" and nominal["final_position_error_m"] < 0.05
    assert answer["input_units"] == ["rpm", "deg"]


def test_every_actuator_working_plans_from_the_moving_start(client: TestClient, cruise) -> None:
    body = {"vehicle": "remus100", "actuators": {"preset": "remus100-fins"}, "start": cruise,
            "goal": {"position": [200.0, 50.0, 10.0], "euler_deg": [0, 0, 30]}}  # fmt: skip
    r = client.post("/v1/replans", json=body)
    assert r.status_code == 200, r.text
    answer = r.json()
    assert answer["status"] == "planned", answer["reason"]
    assert answer["word"].startswith("recovery ") and not answer["heading_free"]
    assert answer["segments"][0]["name"] == "recovery"
    _starts_at(answer, cruise)
    assert answer["verification"]["closed_loop"]["cases"][0]["name"] == "nominal"
    assert np.allclose(answer["samples"]["position"][-1], [200.0, 50.0, 10.0], atol=1e-6)


def test_a_reduced_model_stops_first(client: TestClient) -> None:
    body = {
        "vehicle": "remus100-paper", "actuators": {"preset": "torpedo-surge-rudder"},
        "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0],
                  "velocity": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]},
        "goal": {"position": [20.0, 10.0, 10.0], "euler_deg": [0, 0, 180]},
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    }  # fmt: skip
    r = client.post("/v1/replans", json=body)
    assert r.status_code == 200, r.text
    answer = r.json()
    assert answer["status"] == "planned", answer["reason"]
    stop = answer["stop"]
    assert stop["extent"] == pytest.approx(stop["speed"] * stop["duration_s"] / 3.0)
    # the stop's controls, evaluated from its coefficients, are the samples' at t = 0.05
    t = answer["samples"]["t_s"][1]
    from_coefficients = [sum(c * t**k for k, c in enumerate(row)) for row in stop["coefficients"]]
    assert np.allclose(from_coefficients, answer["samples"]["controls"][1], atol=1e-9)
    assert answer["segments"][0]["t_start_s"] == pytest.approx(stop["duration_s"])
    assert np.allclose(answer["samples"]["velocity"][0], body["start"]["velocity"])


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"commands": [1250.0]}, "start.commands"),
        ({"commands": [1250.0, 25.0]}, "start.commands"),
        ({"velocity": [1.0, 0.0, 0.0]}, "velocity"),
    ],
)
def test_refusals_name_the_field(client: TestClient, cruise, change, field) -> None:
    body = jammed_body(cruise)
    body["start"] = {**body["start"], **change}
    r = client.post("/v1/replans", json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
    assert field in r.text


def test_commands_for_a_reduced_model_are_refused(client: TestClient) -> None:
    body = {
        "vehicle": "remus100-paper", "actuators": {"preset": "torpedo-surge-rudder"},
        "start": {"position": [0.0, 0.0, 10.0], "velocity": [1.0, 0, 0, 0, 0, 0],
                  "commands": [1.0, 0.0]},
        "goal": {"position": [20.0, 10.0, 10.0]},
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    }  # fmt: skip
    r = client.post("/v1/replans", json=body)
    assert r.status_code == 422 and "start.commands" in r.text, r.text


def test_plans_and_their_exports_start_where_the_vehicle_is(client: TestClient, cruise) -> None:
    """``POST /v1/plans`` with a moving start is the re-plan answered as a plan, and the
    plan exports (the same body) give its mission files: the samples CSV's first row is
    the given state."""
    body = {"vehicle": "remus100", "actuators": {"preset": "remus100-fins"}, "start": cruise,
            "goal": {"position": [120.0, -40.0, 10.0], "euler_deg": [0, 0, -60]}}  # fmt: skip
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["status"] == "planned" and plan["word"].startswith("recovery ")
    assert "analysis" not in plan
    _starts_at(plan, cruise)
    csv = client.post("/v1/exports/plans/samples.csv", json=body)
    assert csv.status_code == 200, csv.text
    header, first = csv.text.splitlines()[:2]
    row = dict(zip(header.split(","), (float(v) for v in first.split(",")), strict=True))
    assert row["t_s"] == 0.0
    assert [row["north_m"], row["east_m"], row["down_m"]] == pytest.approx(cruise["position"])
    assert row["u_mps"] == pytest.approx(cruise["velocity"][0], abs=1e-9)
    kml = client.post("/v1/exports/plans/path.kml?latitude_deg=41.5&longitude_deg=-70.6",
                      json=body)  # fmt: skip
    assert kml.status_code == 200 and "<coordinates>" in kml.text, kml.text[:300]


def test_a_jammed_rudders_turn_is_not_asked_for(client: TestClient) -> None:
    """``POST /v1/trims`` of the jammed set: the turn follows from the jam, so a turn rate
    or a rudder angle asked of it is refused naming that field."""
    actuators = {"preset": "remus100-rudder-jammed", "parameters": {"rudder_jammed_deg": 5}}
    for field, value in (("turn_rate_deg_s", 5.0), ("rudder_deg", 3.0)):
        body = {"vehicle": "remus100", "actuators": actuators, "rpm": 1250.0, field: value}
        r = client.post("/v1/trims", json=body)
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
        assert r.json()["field"].endswith(field), r.text
