"""The trims' and the envelope's refusals, each by the layer that owns it (issue 30).

``tests/service/test_api_trims.py`` checks that each bad trim request is a 422 naming
its field; it does not say which layer refused it, so a schema bound switched off
passes there whenever the domain refuses the same input (the ballast beyond 50 N is
refused by both: ``service/schemas/common.py``'s ``_within(-50, 50)`` and
``models/remus100.py``'s ``MAX_NET_BUOYANCY_N``).  Here each row states the problem
``type`` as well, read from the declarations: the schema's ``Field``/``Query`` bounds,
``extra="forbid"`` and ``strict=True`` (``/problems/validation-error``, with the
``errors`` list), and the domain's ``DomainError``/``ModelError`` in
``service/routers/trims.py``, ``service/routers/vehicles.py`` and ``models/trims.py``
(``/problems/domain-error``, one field, no list).
"""

from __future__ import annotations

import copy
from typing import Any

import pytest
from fastapi.testclient import TestClient

SCHEMA = "/problems/validation-error"
DOMAIN = "/problems/domain-error"
PROBLEM = "application/problem+json"

TRIM: dict[str, Any] = {
    "vehicle": "remus100",
    "actuators": {"preset": "remus100-fins"},
    "rpm": 1200,
}


def _problem(r: Any, type_: str, field: str, reason: str) -> None:
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == PROBLEM
    problem = r.json()
    assert problem["type"] == type_, problem
    assert problem["field"] == field, problem
    assert reason.lower() in problem["detail"].lower(), problem
    if type_ == SCHEMA:
        assert problem["errors"] and problem["errors"][0]["path"] == field, problem
    else:
        assert "errors" not in problem, problem


TRIM_CASES = [
    # the schema's: TrimRequest's Field bounds, extra="forbid", strict=True
    ({"rpm": -5}, SCHEMA, "body.rpm", "greater than 0"),
    ({"rpm": 2e5}, SCHEMA, "body.rpm", "less than or equal to 100000"),
    ({"rpm": "1200"}, SCHEMA, "body.rpm", "valid number"),
    ({"turn_rate_deg_s": 400.0}, SCHEMA, "body.turn_rate_deg_s", "360"),
    ({"rudder_deg": -95.0}, SCHEMA, "body.rudder_deg", "-90"),
    ({"depth_rate_mps": 11.0}, SCHEMA, "body.depth_rate_mps", "10"),
    ({"turn": 3}, SCHEMA, "body.turn", "extra"),
    ({"fluid": "thick"}, SCHEMA, "body.fluid", "ideal"),
    (
        {"vehicle": {"preset": "remus100", "parameters": {"net_buoyancy_n": 80}}},
        SCHEMA,
        "body.vehicle.parameters.net_buoyancy_n",
        "50",
    ),
    # the domain's: service/routers/trims.py (physical_model, the rpm bound) and
    # models/trims.py (solve_trim, _layout)
    ({"fluid": "ideal"}, DOMAIN, "body.fluid", "no drag"),
    ({"vehicle": "remus100-paper"}, DOMAIN, "body.vehicle", "reduced model"),
    ({"actuators": {"preset": "torpedo-surge-rudder"}}, DOMAIN, "body.actuators", "physical"),
    ({"rpm": 2000}, DOMAIN, "body.rpm", "max_rpm 1500"),
    ({"turn_rate_deg_s": 3.0, "rudder_deg": 2.0}, DOMAIN, "body.rudder_deg", "not both"),
    (
        {"actuators": {"preset": "remus100-no-rudder"}, "rudder_deg": 3.0},
        DOMAIN,
        "body.rudder_deg",
        "no commanded rudder",
    ),
]


@pytest.mark.parametrize(
    ("changes", "type_", "field", "reason"),
    [pytest.param(*case, id=f"{case[2]}:{case[1].rsplit('/', 1)[-1]}") for case in TRIM_CASES],
)
def test_each_trim_refusal_is_its_own_layers(
    client: TestClient, changes: dict[str, Any], type_: str, field: str, reason: str
) -> None:
    body = {**copy.deepcopy(TRIM), **changes}
    _problem(client.post("/v1/trims", json=body), type_, field, reason)


def test_the_trim_base_request_and_the_bounds_edges_are_accepted(client: TestClient) -> None:
    # the rows above differ from TRIM by the change they name, so TRIM itself must
    # pass both layers; and each schema bound is the edge itself, not a tighter one
    # (the edges: 360 deg/s, 90 deg, 10 m/s are the schema's; the domain answers them
    # with a 200, trimmed or infeasible, as a well-formed request about the vehicle)
    for changes in (
        {},
        {"turn_rate_deg_s": 360.0},
        {"rudder_deg": -90.0},
        {"depth_rate_mps": 10.0},
    ):
        r = client.post("/v1/trims", json={**TRIM, **changes})
        assert r.status_code == 200, (changes, r.text)
        assert r.json()["status"] in ("trimmed", "infeasible")
    # the ballast's bound, 50 N, is accepted by both layers
    edge = {**TRIM, "vehicle": {"preset": "remus100", "parameters": {"net_buoyancy_n": 50.0}}}
    assert client.post("/v1/trims", json=edge).status_code == 200


ENVELOPE_CASES = [
    # the schema's: get_envelope's Query bounds (control_margin in [0, 0.9), the ballast
    # within 50 N)
    ({"control_margin": 0.9}, SCHEMA, "query.control_margin", "less than 0.9"),
    ({"control_margin": -0.1}, SCHEMA, "query.control_margin", "greater than or equal to 0"),
    ({"net_buoyancy_n": 60.0}, SCHEMA, "query.net_buoyancy_n", "50"),
    # the domain's: service/routers/vehicles.py's _envelope
    ({"actuators": "torpedo-surge-rudder"}, DOMAIN, "query.actuators", "physical"),
    ({"actuators": "no-such-set"}, DOMAIN, "query.actuators", "unknown actuator preset"),
]


@pytest.mark.parametrize(
    ("params", "type_", "field", "reason"),
    [pytest.param(*case, id=f"{case[2]}:{case[1].rsplit('/', 1)[-1]}") for case in ENVELOPE_CASES],
)
def test_each_envelope_refusal_is_its_own_layers(
    client: TestClient, params: dict[str, Any], type_: str, field: str, reason: str
) -> None:
    query = {"actuators": "remus100-fins", **params}
    _problem(client.get("/v1/vehicles/remus100/envelope", params=query), type_, field, reason)


def test_the_envelope_of_a_reduced_vehicle_is_the_domain_s_refusal(client: TestClient) -> None:
    # a preset that exists but has no lift: the domain's (the path names a vehicle)
    r = client.get("/v1/vehicles/remus100-paper/envelope", params={"actuators": "remus100-fins"})
    _problem(r, DOMAIN, "path.name", "reduced model")
    r = client.get("/v1/vehicles/remus100-paper/envelope", params={"net_buoyancy_n": 2.0})
    _problem(r, DOMAIN, "query.net_buoyancy_n", "remus100")


# A physical survey: the body tests/service/test_api_physical_plans.py's
# test_a_physical_survey_over_http_and_its_mission_file answers with a 200 (not planned
# again here: it builds the maneuver library and flies every leg).
SURVEY: dict[str, Any] = {
    "vehicle": "remus100",
    "actuators": {"preset": "remus100-fins"},
    "area": {
        "origin_ned": [0.0, 0.0, 10.0],
        "heading_deg": 0.0,
        "length_m": 120.0,
        "width_m": 60.0,
        "lane_spacing_m": 30.0,
    },
}
KINEMATIC = {"vehicle": "remus100-paper", "actuators": {"preset": "torpedo-surge-rudder"}}

SURVEY_CASES = [
    # the schema's: the ControlMargin and CruiseRpm types of service/schemas/plans.py
    ({"control_margin": 0.95}, SCHEMA, "body.control_margin", "0.9"),
    ({"control_margin": -0.1}, SCHEMA, "body.control_margin", "greater than or equal to 0"),
    ({"cruise_rpm": -5}, SCHEMA, "body.cruise_rpm", "greater than 0"),
    # the domain's: service/usecases/survey.py (refine_turns, accepted on a physical
    # vehicle since issue 25 item 6, with a relation the schema cannot state),
    # service/usecases/physical_plan.py (cruise_rpm for a kinematic one) and the
    # library's LibraryError (a cruise beyond the margin)
    (
        {"refine_turns": {"objective": "time", "horizon_s": 30.0}},
        DOMAIN,
        "body.refine_turns.horizon_s",
        "needs [min, max]",
    ),
    ({"cruise_rpm": 1500}, DOMAIN, "body.cruise_rpm", "1350 rpm"),
    ({**KINEMATIC, "cruise_rpm": 1200}, DOMAIN, "body.cruise_rpm", "only for physical"),
]


@pytest.mark.parametrize(
    ("changes", "type_", "field", "reason"),
    [pytest.param(*case, id=f"{case[2]}:{case[1].rsplit('/', 1)[-1]}") for case in SURVEY_CASES],
)
def test_each_physical_survey_refusal_is_its_own_layers(
    client: TestClient, changes: dict[str, Any], type_: str, field: str, reason: str
) -> None:
    body = {**copy.deepcopy(SURVEY), **changes}
    _problem(client.post("/v1/missions/survey", json=body), type_, field, reason)
