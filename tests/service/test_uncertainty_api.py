"""The uncertainty box at the API (issue 33): ``tracking.uncertainty`` in, the box's
cases and ``verification.closed_loop.margin`` out; a box that does not hold the nominal
model is a 422 naming the field."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.service.test_tracking_api import straight


@pytest.mark.parametrize(
    ("uncertainty", "field"),
    [
        ({"drag_scale": [1.1, 1.3]}, "body.tracking.uncertainty.drag_scale"),
        ({"drag_scale": [0.9, 0.95]}, "body.tracking.uncertainty.drag_scale"),
        ({"inertia_scale": [0.01, 1.1]}, "body.tracking.uncertainty.inertia_scale"),
        ({"drag_scale": [0.9]}, "body.tracking.uncertainty.drag_scale"),
        ({"added_mass_scale": [0.9, "x"]}, "body.tracking.uncertainty.added_mass_scale[1]"),
        ({"margin": "yes"}, "body.tracking.uncertainty.margin"),
    ],
)
def test_a_bad_box_is_named(client: TestClient, uncertainty: dict, field: str) -> None:
    body = straight()
    body["tracking"] = {"uncertainty": uncertainty}
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 422, r.text
    problem = r.json()
    fields = [problem.get("field")] + [e.get("field") for e in problem.get("errors", [])]
    assert field in fields, problem


def test_the_schema_states_the_rule_the_validator_holds(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    box = spec["components"]["schemas"]["UncertaintySpec"]["properties"]
    lo, hi = box["drag_scale"]["prefixItems"]
    assert (lo["minimum"], lo["maximum"], hi["minimum"], hi["maximum"]) == (0.0, 1.0, 1.0, 100.0)
    assert box["inertia_scale"]["prefixItems"][0]["minimum"] == 0.1


def test_the_answer_carries_the_box_and_its_margin(client: TestClient) -> None:
    body = straight()
    body["tracking"] = {"uncertainty": {"drag_scale": [0.8, 1.2], "inertia_scale": [0.95, 1.05]}}
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 200, r.text
    closed = r.json()["verification"]["closed_loop"]
    names = [c["name"] for c in closed["cases"]]
    assert names[-5:] == [
        "box_drag_0.8_inertia_0.95",
        "box_drag_0.8_inertia_1.05",
        "box_drag_1.2_inertia_0.95",
        "box_drag_1.2_inertia_1.05",
        "box_drag_1_inertia_1",
    ]
    margin = closed["margin"]
    # the box's corners end within 0.5 m and 5 deg, or robust says they do not
    corners = [c for c in closed["cases"] if c["name"].startswith("box_")][:4]
    held = all(
        c["final_position_error_m"] <= 0.5 and c["final_attitude_error_rad"] <= 0.0873
        for c in corners
    )
    assert closed["robust"] is held and (margin["fraction"] >= 1.0) is held
    # the scales it reaches are the requested box scaled about the nominal model
    f = margin["fraction"]
    assert margin["drag_scale"] == pytest.approx([1 - 0.2 * f, 1 + 0.2 * f])
    assert margin["inertia_scale"] == pytest.approx([1 - 0.05 * f, 1 + 0.05 * f])
    # without the margin: the box's cases, no search
    body["tracking"]["uncertainty"]["margin"] = False
    closed = client.post("/v1/plans", json=body).json()["verification"]["closed_loop"]
    assert closed["margin"] is None and len(closed["cases"]) == len(names)
