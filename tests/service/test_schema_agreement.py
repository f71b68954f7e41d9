"""The OpenAPI document and the request models agree on what they accept.

Where a rule lives both in a model's validator and, hand-written, in its JSON Schema (one
actuator source, one survey-area form, one attitude), random objects built from valid and
null parts are judged by both: the published schema (an independent validator,
``jsonschema_rs``) and the pydantic model.  Every disagreement is a contract bug: a
request a generated client builds and the service refuses, or the reverse.
"""

from __future__ import annotations

import random
from typing import Any

import jsonschema_rs
import pytest
from pydantic import BaseModel, TypeAdapter, ValidationError

from service.app import create_app
from service.schemas.common import ActuatorSpec, PoseSpec
from service.schemas.survey import SurveyAreaSpec

DRAWS = 6000
_SPEC = create_app().openapi()

GEO = {"latitude_deg": 1.0, "longitude_deg": 2.0}
AREA_PARTS: dict[str, Any] = {
    "origin_ned": [0.0, 0.0, 5.0],
    "length_m": 100.0,
    "width_m": 50.0,
    "lane_spacing_m": 10.0,
    "swath_width_m": 20.0,
    "overlap": 0.1,
    "geojson": {"type": "Polygon", "coordinates": [[[0, 0], [0, 0.01], [0.01, 0.01], [0, 0]]]},
    "qgc_plan": {"fileType": "Plan", "geoFence": {"polygons": []}},
    "kml": "<kml/>",
    "corner": GEO,
    "origin": GEO,
    "bearing_deg": 10.0,
    "lane_angle_deg": 3.0,
    "entry_corner": "north-west",
    "depth_m": 5.0,
    "altitude_m": 3.0,
    "seafloor_depth_m": 50.0,
    "turn_around_distance_m": 5.0,
}
ACTUATOR_PARTS: dict[str, Any] = {
    "preset": "torpedo-surge-rudder",
    "coordinates": [1, 5, 6],
    "fields": [[1.0, 0, 0, 0, 0, 0]],
    "thrusters": [{"name": "t", "position_m": [0, 0, 0], "direction": [1, 0, 0]}],
    "parameters": {},
    "names": ["a"],
}
POSE_PARTS: dict[str, Any] = {
    "position": [0.0, 1.0, 2.0],
    "quaternion": [1.0, 0, 0, 0],
    "euler_deg": [0.0, 0, 90],
}


def schema_of(name: str) -> jsonschema_rs.Draft202012Validator:
    return jsonschema_rs.Draft202012Validator(
        {**_SPEC["components"]["schemas"][name], "components": _SPEC["components"]}
    )


def draw(rng: random.Random, parts: dict[str, Any]) -> dict[str, Any]:
    """Each part absent, null or valid."""
    return {k: (v if rng.random() < 0.6 else None) for k, v in parts.items() if rng.random() < 0.5}


def model_accepts(model: Any, value: dict[str, Any]) -> bool:
    try:
        if isinstance(model, type) and issubclass(model, BaseModel):
            model.model_validate(value)
        else:
            TypeAdapter(model).validate_python(value)
    except ValidationError:
        return False
    return True


@pytest.mark.parametrize(
    ("model", "schema_name", "parts", "extra"),
    [
        (SurveyAreaSpec, "SurveyAreaSpec", AREA_PARTS, {"turn_around_distance_m": 0.0}),
        (PoseSpec, "PoseSpec", POSE_PARTS, {}),
    ],
)
def test_schema_and_model_agree(
    model: Any, schema_name: str, parts: dict[str, Any], extra: dict[str, Any]
) -> None:
    validator = schema_of(schema_name)
    rng = random.Random(7)
    accepted = disagreements = 0
    for _ in range(DRAWS):
        value = draw(rng, parts)
        for key, alternative in extra.items():
            if rng.random() < 0.3:
                value[key] = alternative
        by_model = model_accepts(model, value)
        accepted += by_model
        disagreements += by_model != validator.is_valid(value)
    assert disagreements == 0
    assert 0 < accepted < DRAWS  # both verdicts were drawn


def test_actuators_schema_and_model_agree() -> None:
    body = _SPEC["components"]["schemas"]["DecouplingRequest"]["properties"]["actuators"]
    validator = jsonschema_rs.Draft202012Validator({**body, "components": _SPEC["components"]})
    rng = random.Random(7)
    accepted = disagreements = 0
    for _ in range(DRAWS):
        value = draw(rng, ACTUATOR_PARTS)
        by_model = model_accepts(ActuatorSpec, value)
        accepted += by_model
        disagreements += by_model != validator.is_valid(value)
    assert disagreements == 0
    assert 0 < accepted < DRAWS
