"""Each refusal is made by the layer that owns it, and says so in its problem ``type``.

Two layers refuse bad input with a 422 naming a field: the schema (pydantic, problem
type ``/problems/validation-error``, with ``errors`` listing each bad field) and the
domain (``service.usecases.convert``, ``models``: ``/problems/domain-error``); the service's
limits are a third (``/problems/limit-exceeded``).  A test that checks the status and
the field only cannot tell them apart: a schema validator switched off still gives a
422 with the same field when the domain refuses the same input too.  So every row of
the table states the type, the field and a word of the reason, for every request model
(plans, decoupling, connection, survey, refinements).

The expected fields and types are read from the schemas' declarations
(``service/schemas/``) and the adapter's checks (``service/adapter.py``), not from the
answers.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings

SCHEMA = "/problems/validation-error"
DOMAIN = "/problems/domain-error"
LIMIT = "/problems/limit-exceeded"
PROBLEM = "application/problem+json"

DROP = object()  # a key to remove from the body

ACTUATORS = {"preset": "torpedo-surge-rudder", "max_controls": [20.0, 10.0]}
POSE = {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}
LIMITS = {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5}

BASES: dict[str, dict[str, Any]] = {
    "/v1/decoupling": {"vehicle": "remus100-paper", "actuators": ACTUATORS},
    "/v1/connection": {"vehicle": "remus100-paper"},
    "/v1/plans": {
        "vehicle": "remus100-paper",
        "actuators": ACTUATORS,
        "start": POSE,
        "goal": {"position": [20.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
        "limits": LIMITS,
    },
    "/v1/missions/survey": {
        "vehicle": "remus100-paper",
        "actuators": ACTUATORS,
        "area": {
            "origin_ned": [0.0, 0.0, 10.0],
            "length_m": 40.0,
            "width_m": 20.0,
            "lane_spacing_m": 20.0,
        },
        "limits": LIMITS,
    },
    "/v1/refinements": {
        "vehicle": "remus100-paper",
        "actuators": ACTUATORS,
        "start": POSE,
        "goal": {"position": [10.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
        "limits": LIMITS,
        "refine": {"intervals": 10, "horizon_s": 20.0},
    },
}

GEO_AREA = {
    "corner": {"latitude_deg": 41.52, "longitude_deg": -70.67},
    "bearing_deg": 0.0,
    "length_m": 40.0,
    "width_m": 20.0,
    "lane_spacing_m": 20.0,
    "depth_m": 10.0,
}

# A symmetric 6x6 with a negative eigenvalue (diag 1 .. 1, -1): every entry is within
# the schema's bounds, so only the domain can refuse it.
INDEFINITE = [[float(i == j) * (-1.0 if i == 5 else 1.0) for j in range(6)] for i in range(6)]
ASYMMETRIC = [
    [float(i == j) + (0.5 if (i, j) == (0, 1) else 0.0) for j in range(6)] for i in range(6)
]
PARAMETERS = {
    "mass_kg": 30.0,
    "metric": [30, 60, 60, 0.1, 5, 5],
    "drag": [4, 130, 130, 0.1, 190, 90],
}


def _case(
    path: str,
    changes: dict[str, Any],
    type_: str,
    field: str,
    reason: str,
    status: int = 422,
) -> Any:
    return pytest.param(path, changes, status, type_, field, reason, id=f"{path}:{field}")


def _dotted_set(body: dict[str, Any], key: str, value: Any) -> None:
    *parents, last = key.split(".")
    node = body
    for name in parents:
        node = node.setdefault(name, {})
    if value is DROP:
        del node[last]
    else:
        node[last] = value


CASES = [
    # -- the schema's refusals (pydantic) ------------------------------------------
    _case("/v1/decoupling", {"actuators": DROP}, SCHEMA, "body.actuators", "required"),
    _case("/v1/decoupling", {"vehicle": "no-such-auv"}, SCHEMA, "body.vehicle", "unknown"),
    _case("/v1/decoupling", {"fluid": "water"}, SCHEMA, "body.fluid", "ideal"),
    _case("/v1/decoupling", {"colour": "red"}, SCHEMA, "body.colour", "extra"),
    _case("/v1/decoupling", {"candidates": [[1, 0, 0, 0, 0]]}, SCHEMA, "body.candidates[0]", "6"),
    _case(
        "/v1/decoupling",
        {"candidates": [[2e6, 0, 0, 0, 0, 0]]},
        SCHEMA,
        "body.candidates[0][0]",
        "1000000",
    ),
    _case(
        "/v1/decoupling",
        {"vehicle": {**PARAMETERS, "drag": [-1, 0, 0, 0, 0, 0]}},
        SCHEMA,
        "body.vehicle.drag[0]",
        "greater than or equal to 0",
    ),
    _case(
        "/v1/decoupling",
        {"vehicle": {**PARAMETERS, "mass_kg": 0.0}},
        SCHEMA,
        "body.vehicle.mass_kg",
        "greater than or equal to 0.001",
    ),
    _case(
        "/v1/decoupling",
        {"vehicle": {**PARAMETERS, "metric": INDEFINITE[:5]}},
        SCHEMA,
        "body.vehicle.metric",
        "6 items",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {"preset": "torpedo-surge-rudder", "coordinates": [1]}},
        SCHEMA,
        "body.actuators",
        "exactly one",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {"coordinates": [1, 1]}},
        SCHEMA,
        "body.actuators.coordinates",
        "distinct",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {"coordinates": [7]}},
        SCHEMA,
        "body.actuators.coordinates[0]",
        "less than or equal to 6",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {**ACTUATORS, "max_controls": [0.0, 1.0]}},
        SCHEMA,
        "body.actuators.max_controls[0]",
        "greater than 0",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {"preset": "torpedo-surge-rudder", "parameters": {"yaw": 1.0}}},
        SCHEMA,
        "body.actuators.parameters.yaw",
        "extra",
    ),
    _case("/v1/connection", {"drag_signs": [1, 1, 1, 1, 1]}, SCHEMA, "body.drag_signs", "6"),
    _case("/v1/connection", {"vehicle": 3}, SCHEMA, "body.vehicle", "object"),
    _case("/v1/plans", {"limits.max_speed_mps": 0.0}, SCHEMA, "body.limits.max_speed_mps", "0.001"),
    _case(
        "/v1/plans",
        {"limits.max_angular_rate_radps": 101.0},
        SCHEMA,
        "body.limits.max_angular_rate_radps",
        "100",
    ),
    _case(
        "/v1/plans",
        {"start.quaternion": [1, 0, 0, 0]},
        SCHEMA,
        "body.start",
        "not both",
    ),
    _case("/v1/plans", {"goal.position": [1.0, 2.0]}, SCHEMA, "body.goal.position", "3"),
    _case(
        "/v1/plans",
        {"goal.euler_deg": [0, 0, 4000]},
        SCHEMA,
        "body.goal.euler_deg[2]",
        "3600",
    ),
    _case("/v1/plans", {"segment_budget": 9}, SCHEMA, "body.segment_budget", "8"),
    _case("/v1/plans", {"segment_budget": "3"}, SCHEMA, "body.segment_budget", "integer"),
    _case("/v1/plans", {"sample_dt_s": 0.0}, SCHEMA, "body.sample_dt_s", "0.001"),
    _case("/v1/plans", {"profile": "linear"}, SCHEMA, "body.profile", "cubic"),
    _case("/v1/plans", {"seed": -1}, SCHEMA, "body.seed", "0"),
    _case("/v1/plans", {"current_ned_mps": [101, 0, 0]}, SCHEMA, "body.current_ned_mps[0]", "100"),
    _case(
        "/v1/plans",
        {"tracking": {"weights": {"attitude_deg": 181}}},
        SCHEMA,
        "body.tracking.weights.attitude_deg",
        "180",
    ),
    _case(
        "/v1/plans",
        {"tracking": {"goal_tolerance_m": 0.0}},
        SCHEMA,
        "body.tracking.goal_tolerance_m",
        "0.000000001",
    ),
    _case(
        "/v1/missions/survey",
        {"area.lane_spacing_m": DROP},
        SCHEMA,
        "body.area",
        "lane_spacing_m",
    ),
    _case(
        "/v1/missions/survey",
        {"area.swath_width_m": 10.0},
        SCHEMA,
        "body.area",
        "not both",
    ),
    _case(
        "/v1/missions/survey",
        {"area.depth_m": 10.0},
        SCHEMA,
        "body.area",
        "only for a geojson or corner",
    ),
    _case("/v1/missions/survey", {"area.length_m": 0.0}, SCHEMA, "body.area.length_m", "0"),
    _case(
        "/v1/missions/survey",
        {"area.width_m": 2e6},
        SCHEMA,
        "body.area.width_m",
        "1000000",
    ),
    _case(
        "/v1/missions/survey",
        {"area": {**GEO_AREA, "altitude_m": 5.0}},
        SCHEMA,
        "body.area",
        "depth_m, or altitude_m",
    ),
    _case(
        "/v1/missions/survey",
        {"area": {**GEO_AREA, "corner": {"latitude_deg": 90.0, "longitude_deg": 0.0}}},
        SCHEMA,
        "body.area.corner.latitude_deg",
        "90",
    ),
    _case(
        "/v1/missions/survey",
        {"area": {**GEO_AREA, "overlap": 1.0, "swath_width_m": 20.0}, "area.lane_spacing_m": DROP},
        SCHEMA,
        "body.area.overlap",
        "1",
    ),
    _case(
        "/v1/missions/survey",
        {"average_speed_mps": 0.0},
        SCHEMA,
        "body.average_speed_mps",
        "0.001",
    ),
    _case(
        "/v1/missions/survey",
        {"turn_segment_budget": 0},
        SCHEMA,
        "body.turn_segment_budget",
        "1",
    ),
    _case(
        "/v1/missions/survey",
        {"refine_turns": {"intervals": 1}},
        SCHEMA,
        "body.refine_turns.intervals",
        "2",
    ),
    _case(
        "/v1/missions/survey",
        {"refine_turns": {"control_margin": 0.95}},
        SCHEMA,
        "body.refine_turns.control_margin",
        "0.9",
    ),
    _case("/v1/refinements", {"refine.intervals": 1}, SCHEMA, "body.refine.intervals", "2"),
    _case("/v1/refinements", {"refine.degree": 8}, SCHEMA, "body.refine.degree", "7"),
    _case("/v1/refinements", {"refine.scheme": "euler"}, SCHEMA, "body.refine.scheme", "radau"),
    _case(
        "/v1/refinements",
        {"refine.objective": "fuel"},
        SCHEMA,
        "body.refine.objective",
        "energy",
    ),
    _case("/v1/refinements", {"refine.solver": "snopt"}, SCHEMA, "body.refine.solver", "ipopt"),
    _case("/v1/refinements", {"refine.horizon_s": 0.0}, SCHEMA, "body.refine.horizon_s", "0.001"),
    _case(
        "/v1/refinements",
        {"refine.horizon_s": [5.0]},
        SCHEMA,
        "body.refine.horizon_s",
        "2",
    ),
    _case("/v1/refinements", {"refine.max_cpu_s": 0.0}, SCHEMA, "body.refine.max_cpu_s", "0"),
    _case("/v1/refinements", {"refine.tolerance": 1.0}, SCHEMA, "body.refine.tolerance", "1"),
    _case(
        "/v1/refinements",
        {"refine.control_margin": 1.0},
        SCHEMA,
        "body.refine.control_margin",
        "0.9",
    ),
    _case("/v1/refinements", {"refine.trim_rpm": 0.0}, SCHEMA, "body.refine.trim_rpm", "0"),
    _case(
        "/v1/refinements",
        {"refine.depth_band_m": [1.0]},
        SCHEMA,
        "body.refine.depth_band_m",
        "2",
    ),
    _case(
        "/v1/refinements",
        {"refine.max_control_rates": [0.0, 1.0]},
        SCHEMA,
        "body.refine.max_control_rates[0]",
        "0",
    ),
    _case(
        "/v1/refinements",
        {"refine.warm_start": "cold"},
        SCHEMA,
        "body.refine.warm_start",
        "best",
    ),
    # -- the domain's refusals (service.usecases.convert, models) -----------------------------
    _case(
        "/v1/decoupling",
        {"vehicle": {**PARAMETERS, "metric": INDEFINITE}},
        DOMAIN,
        "body.vehicle.metric",
        "positive definite",
    ),
    _case(
        "/v1/decoupling",
        {"vehicle": {**PARAMETERS, "metric": ASYMMETRIC}},
        DOMAIN,
        "body.vehicle.metric",
        "symmetric",
    ),
    _case(
        "/v1/decoupling",
        {"candidates": [[0, 0, 0, 0, 0, 0]]},
        DOMAIN,
        "body.candidates[0]",
        "zeros",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {"fields": [[0, 0, 0, 0, 0, 0]]}},
        DOMAIN,
        "body.actuators.fields[0]",
        "zeros",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {**ACTUATORS, "names": ["a"]}},
        DOMAIN,
        "body.actuators.names",
        "2 names",
    ),
    _case(
        "/v1/decoupling",
        {"actuators": {"preset": "remus100-fins"}},
        DOMAIN,
        "body.actuators",
        "physical actuators",
    ),
    _case("/v1/decoupling", {"vehicle": "remus100"}, DOMAIN, "body.vehicle", "lift"),
    _case(
        "/v1/connection",
        {"vehicle": {**PARAMETERS, "metric": INDEFINITE}},
        DOMAIN,
        "body.vehicle.metric",
        "positive definite",
    ),
    _case(
        "/v1/connection",
        {"actuators": {"fields": [[0, 0, 0, 0, 0, 0]]}},
        DOMAIN,
        "body.actuators.fields[0]",
        "zeros",
    ),
    _case(
        "/v1/plans",
        {"goal.quaternion": [0, 0, 0, 0], "goal.euler_deg": DROP},
        DOMAIN,
        "body.goal.quaternion",
        "zero",
    ),
    _case(
        "/v1/plans",
        {"vehicle": {**PARAMETERS, "metric": INDEFINITE}},
        DOMAIN,
        "body.vehicle.metric",
        "positive definite",
    ),
    _case(
        "/v1/plans",
        {"actuators": {"preset": "remus100-fins", "max_controls": [1.0, 1.0, 1.0]}},
        DOMAIN,
        "body.actuators.max_controls",
        "in their entries",
    ),
    _case(
        "/v1/missions/survey",
        {"area": {**GEO_AREA, "origin": {"latitude_deg": 41.0, "longitude_deg": -70.0}}},
        DOMAIN,
        "body.area.origin",
        "corner",
    ),
    _case(
        "/v1/missions/survey",
        {"refine_turns": {"horizon_s": [10.0, 5.0]}},
        DOMAIN,
        "body.refine_turns.horizon_s",
        "min <= max",
    ),
    _case(
        "/v1/refinements",
        {"refine.horizon_s": [10.0, 5.0]},
        DOMAIN,
        "body.refine.horizon_s",
        "min <= max",
    ),
    _case(
        "/v1/refinements",
        {"refine.depth_band_m": [5.0, 1.0]},
        DOMAIN,
        "body.refine.depth_band_m",
        "z_min <= z_max",
    ),
    _case(
        "/v1/refinements",
        {"vehicle": {**PARAMETERS, "metric": INDEFINITE}},
        DOMAIN,
        "body.vehicle.metric",
        "positive definite",
    ),
    _case(
        "/v1/refinements", {"refine.trim_rpm": 1000.0}, DOMAIN, "body.refine.trim_rpm", "propeller"
    ),
    # -- the service's limits (service.settings) -------------------------------------
    _case(
        "/v1/refinements",
        {"refine.intervals": 201},
        LIMIT,
        "body.refine.intervals",
        "200",
    ),
    _case(
        "/v1/refinements",
        {"refine.horizon_s": 3601.0},
        LIMIT,
        "body.refine.horizon_s",
        "3600",
    ),
    _case(
        "/v1/missions/survey",
        {"refine_turns": {"intervals": 201}},
        LIMIT,
        "body.refine_turns.intervals",
        "200",
    ),
]


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    tmp: Path = tmp_path_factory.mktemp("refusals")
    settings = Settings(db_path=tmp / "jobs.sqlite3", workers=1, plan_workers=0, log_json=True)
    with TestClient(create_app(settings), raise_server_exceptions=False) as test_client:
        yield test_client


@pytest.mark.parametrize(("path", "changes", "status", "type_", "field", "reason"), CASES)
def test_each_refusal_is_its_own_layers(
    client: TestClient,
    path: str,
    changes: dict[str, Any],
    status: int,
    type_: str,
    field: str,
    reason: str,
) -> None:
    body = copy.deepcopy(BASES[path])
    for key, value in changes.items():
        _dotted_set(body, key, value)
    r = client.post(path, json=body)
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == PROBLEM
    problem = r.json()
    assert problem["type"] == type_, problem
    assert problem["field"] == field, problem
    assert reason.lower() in problem["detail"].lower(), problem
    if type_ == SCHEMA:  # the schema's own list, one entry per bad field
        assert problem["errors"] and problem["errors"][0]["path"] == field, problem
    else:  # the domain and the limits name one field, and list none
        assert "errors" not in problem, problem


@pytest.mark.parametrize("path", sorted(BASES))
def test_each_base_request_is_accepted(client: TestClient, path: str) -> None:
    # the table's rows differ from these bodies by the change they name, so each base
    # must itself pass both layers (or each row could be refused for another reason)
    r = client.post(path, json=BASES[path])
    assert r.status_code in (200, 202), r.text
