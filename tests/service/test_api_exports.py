"""Mission exports and geographic surveys through the HTTP API and the CLI."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from missions.exports.formats import FORMATS
from service.schemas.plans import PlanRequest
from service.schemas.survey import SurveyRequest, SurveyResponse
from tests.missions.test_lanes import bay_and_island

PROBLEM = "application/problem+json"


def example(model: Any) -> dict[str, Any]:
    return copy.deepcopy(model.model_config["json_schema_extra"]["examples"][0])


def geo_survey(**area: Any) -> dict[str, Any]:
    body = example(SurveyRequest)
    body.pop("average_speed_mps")
    body["actuators"] = {"coordinates": [1, 2, 3, 4, 5, 6]}
    body["limits"] = {"max_speed_mps": 1.5, "max_angular_rate_radps": 0.3}
    body["area"] = {
        "geojson": bay_and_island(),
        "lane_spacing_m": 50.0,
        "lane_angle_deg": 0.0,
        "turn_around_distance_m": 10.0,
        "entry_corner": "south-west",
        "depth_m": 15.0,
        **area,
    }
    return body


def test_geojson_survey_answers_with_its_origin_and_cells(client: TestClient) -> None:
    r = client.post("/v1/missions/survey", json=geo_survey())
    assert r.status_code == 200, r.text
    out = SurveyResponse.model_validate(r.json())
    first = bay_and_island()["geometry"]["coordinates"][0][0]
    assert out.origin is not None
    assert (out.origin.longitude_deg, out.origin.latitude_deg) == pytest.approx(tuple(first))
    assert out.cells is not None and out.cells >= 4 and out.lane_angle_deg == 0.0
    assert len(out.legs) == 2 * out.lane_count - 1
    assert out.legs[0].start.position[2] == 15.0


def test_imc_corner_survey_in_altitude_mode(client: TestClient) -> None:
    body = geo_survey()
    body["area"] = {
        "corner": {"latitude_deg": 41.5, "longitude_deg": -70.7},
        "bearing_deg": 45.0,
        "length_m": 300.0,
        "width_m": 100.0,
        "side": "port",
        "swath_width_m": 40.0,
        "overlap": 0.5,
        "altitude_m": 5.0,
        "seafloor_depth_m": 30.0,
    }
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["lane_count"] == 5 and out["lane_spacing_m"] == pytest.approx(20.0)
    assert out["lane_angle_deg"] == 45.0 and out["legs"][0]["start"]["position"][2] == 25.0


@pytest.mark.parametrize("name", list(FORMATS))
def test_survey_exports(client: TestClient, name: str) -> None:
    r = client.post(f"/v1/exports/surveys/{name}", json=geo_survey())
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith(FORMATS[name].media_type)
    assert f'filename="{name}"' in r.headers["content-disposition"]
    if name.endswith((".plan", ".json", ".geojson")):
        json.loads(r.text)
    assert len(r.text) > 200


@pytest.mark.parametrize("name", list(FORMATS))
def test_plan_exports(client: TestClient, name: str) -> None:
    body = example(PlanRequest)
    r = client.post(
        f"/v1/exports/plans/{name}",
        json=body,
        params={"latitude_deg": 41.5, "longitude_deg": -70.7, "waypoint_spacing_m": 2.0},
    )
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith(FORMATS[name].media_type)


def test_export_needs_an_origin_where_the_request_has_none(client: TestClient) -> None:
    r = client.post("/v1/exports/plans/mission.plan", json=example(PlanRequest))
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    assert r.json()["field"] == "query.latitude_deg"
    # a local rectangle has no origin either
    local = example(SurveyRequest)
    r = client.post("/v1/exports/surveys/path.kml", json=local)
    assert r.status_code == 422 and r.json()["field"] == "query.latitude_deg"
    r = client.post(
        "/v1/exports/surveys/path.kml",
        json=local,
        params={"latitude_deg": 41.5, "longitude_deg": -70.7},
    )
    assert r.status_code == 200, r.text
    # and a geographic area has its own
    r = client.post(
        "/v1/exports/surveys/path.kml",
        json=geo_survey(),
        params={"latitude_deg": 41.5, "longitude_deg": -70.7},
    )
    assert r.status_code == 422 and r.json()["field"] == "query.latitude_deg"


def test_a_missing_origin_is_refused_before_the_survey_is_planned(client: TestClient) -> None:
    """The origin is checked first: a local rectangle of lanes too close, without an
    origin, is refused for the origin, not for its lanes (which planning finds)."""
    local = example(SurveyRequest)
    local["area"]["lane_spacing_m"] = 0.01
    r = client.post("/v1/exports/surveys/path.kml", json=local)
    assert r.status_code == 422 and r.json()["field"] == "query.latitude_deg", r.text
    r = client.post(
        "/v1/exports/surveys/path.kml",
        json=local,
        params={"latitude_deg": 41.5, "longitude_deg": -70.7},
    )
    assert r.status_code == 422 and r.json()["field"] == "body.area", r.text


@pytest.mark.parametrize(
    ("area", "field"),
    [
        ({"geojson": {"type": "Point", "coordinates": [0, 0]}}, "area.geojson"),
        (
            {"geojson": {"type": "Polygon", "coordinates": [[[0, 0], [0, 0.01], [0.01, 0]]]}},
            "area.geojson.coordinates[0]",
        ),
        ({"depth_m": None, "altitude_m": 5.0}, "area.seafloor_depth_m"),
        ({"lane_spacing_m": 0.01}, "area.lane_spacing_m"),
    ],
)
def test_bad_areas_are_422_naming_the_field(
    client: TestClient, area: dict[str, Any], field: str
) -> None:
    r = client.post("/v1/exports/surveys/mission.plan", json=geo_survey(**area))
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
    assert r.json()["field"] == f"body.{field}", r.json()


@pytest.mark.parametrize(
    ("area", "where"),
    [
        ({"origin_ned": [0, 0, 10]}, "body.area"),  # two forms at once
        ({"depth_m": 5.0, "altitude_m": 5.0}, "body.area"),
        ({"entry_corner": "north"}, "body.area.entry_corner"),
        ({"turn_around_distance_m": -1}, "body.area.turn_around_distance_m"),
    ],
)
def test_schema_errors_name_the_field(client: TestClient, area: dict[str, Any], where: str) -> None:
    r = client.post("/v1/missions/survey", json=geo_survey(**area))
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    fields = [e["path"] for e in r.json()["errors"]]
    assert where in fields, r.json()


def test_bad_spacing_query_is_422(client: TestClient) -> None:
    r = client.post(
        "/v1/exports/surveys/path.geojson",
        json=geo_survey(),
        params={"waypoint_spacing_m": 0},
    )
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM


# the CLI as processes (22 s on 2 cores)
@pytest.mark.slow
def test_cli_export(tmp_path: Path) -> None:
    request = tmp_path / "survey.json"
    request.write_text(json.dumps(geo_survey()))
    cli = [sys.executable, "-m", "service.cli", "export"]
    done = subprocess.run([*cli, "qgc", str(request)], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    plan = json.loads(done.stdout)
    assert plan["fileType"] == "Plan" and plan["mission"]["items"]
    plan_request = tmp_path / "plan.json"
    plan_request.write_text(json.dumps(example(PlanRequest)))
    done = subprocess.run(
        [
            *cli,
            "ros-path.yaml",
            str(plan_request),
            "--latitude-deg",
            "41.5",
            "--longitude-deg",
            "-70.7",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "frame_id: map" in done.stdout
    bad = subprocess.run(
        [*cli, "kml", str(plan_request)], capture_output=True, text=True, check=False
    )
    assert bad.returncode == 2
    assert json.loads(bad.stderr)["errors"][0]["field"] == "option.latitude_deg"
    unknown = subprocess.run(
        [*cli, "gpx", str(plan_request)], capture_output=True, text=True, check=False
    )
    assert unknown.returncode == 2 and json.loads(unknown.stderr)["errors"][0]["field"] == "format"


def test_moos_grid_query(client: TestClient, tmp_path: Path) -> None:
    texts = {}
    for grid in ("utm", "local"):
        r = client.post(
            "/v1/exports/surveys/moos-waypoints.bhv", json=geo_survey(), params={"moos_grid": grid}
        )
        assert r.status_code == 200, r.text
        texts[grid] = r.text
    default = client.post("/v1/exports/surveys/moos-waypoints.bhv", json=geo_survey())
    assert default.text == texts["utm"] and "grid: UTM zone 19N" in texts["utm"]
    assert "grid: local tangent plane" in texts["local"]
    points = {
        grid: [line for line in text.splitlines() if line.strip().startswith("points")][0]
        for grid, text in texts.items()
    }
    assert points["utm"] != points["local"]
    bad = client.post(
        "/v1/exports/surveys/moos-waypoints.bhv", json=geo_survey(), params={"moos_grid": "mgrs"}
    )
    assert bad.status_code == 422 and bad.headers["content-type"] == PROBLEM
    assert "query.moos_grid" in [e["path"] for e in bad.json()["errors"]], bad.json()
    request = tmp_path / "survey.json"
    request.write_text(json.dumps(geo_survey()))
    cli = [sys.executable, "-m", "service.cli", "export", "moos", str(request)]
    done = subprocess.run([*cli, "--moos-grid", "local"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout == texts["local"]


def drawn_survey(**area: Any) -> dict[str, Any]:
    body = geo_survey(**area)
    body["area"].pop("geojson")
    body["area"]["lane_spacing_m"] = 30.0
    body["area"].pop("lane_angle_deg")
    return body


def test_a_survey_drawn_in_qgc_comes_back_as_a_plan_qgc_reads(client: TestClient) -> None:
    from tests.missions.test_drawn_areas import qgc_survey_plan
    from tests.missions.test_lanes import CONCAVE
    from tests.missions.test_mission_exports import commanded_leg_speeds

    body = drawn_survey(qgc_plan=qgc_survey_plan(CONCAVE["L"][0]))
    r = client.post("/v1/exports/surveys/mission.plan", json=body)
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["fileType"] == "Plan" and plan["mission"]["version"] == 2
    commanded = commanded_leg_speeds(plan["mission"]["items"])
    # the same survey's GeoJSON: the mean planned speed of the stretch into each vertex
    g = client.post("/v1/exports/surveys/path.geojson", json=body)
    assert g.status_code == 200, g.text
    speeds = g.json()["features"][0]["properties"]["speeds_mps"]
    assert len(commanded) == len(speeds) - 1
    for leg, speed in zip(commanded, speeds[1:], strict=True):
        assert abs(leg - speed) <= 0.10 * leg + 1e-3  # QGC's rule: the command before it


def test_a_survey_drawn_in_google_earth_comes_back_as_kml(client: TestClient) -> None:
    from fastkml import kml as fastkml

    from tests.missions.test_drawn_areas import google_earth_kml
    from tests.missions.test_lanes import CONCAVE, lonlat_ring

    body = drawn_survey(kml=google_earth_kml(lonlat_ring(CONCAVE["L"][0])))
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["cells"] == 2  # the L's two arms
    k = client.post("/v1/exports/surveys/path.kml", json=body)
    assert k.status_code == 200, k.text
    doc = fastkml.KML.from_string(k.text.encode())
    path = next(iter(next(iter(doc.features)).features))
    assert path.name == "path" and len(path.geometry.coords) > 10


@pytest.mark.parametrize(
    ("area", "field"),
    [
        ({"kml": "<kml><Document/></kml>"}, "body.area.kml"),
        ({"kml": "<kml"}, "body.area.kml"),
        ({"qgc_plan": {"fileType": "Plan", "mission": {"items": []}}}, "body.area.qgc_plan"),
        (
            {"qgc_plan": {"fileType": "Plan", "mission": {"items": [
                {"type": "ComplexItem", "complexItemType": "survey", "polygon": [[1, 2]]}]}}},
            "body.area.qgc_plan.mission.items[0].polygon",
        ),
    ],
)  # fmt: skip
def test_bad_drawn_areas_are_422_naming_the_field(
    client: TestClient, area: dict[str, Any], field: str
) -> None:
    r = client.post("/v1/exports/surveys/mission.plan", json=drawn_survey(**area))
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM, r.text
    assert r.json()["field"] == field, r.json()


def test_two_drawn_forms_at_once_are_a_schema_error(client: TestClient) -> None:
    body = geo_survey(kml="<kml/>")
    r = client.post("/v1/missions/survey", json=body)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    assert "body.area" in [e["path"] for e in r.json()["errors"]], r.json()
