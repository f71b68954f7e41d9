"""``POST /v1/missions/route`` and ``POST /v1/exports/routes/{file}``: routes through
waypoints on the physical REMUS 100 and on a reduced model, in local NED and in
latitude and longitude; every refusal a 422 naming its field; the files read back by
the tools' readers (those of ``tests/missions/test_mission_exports.py``), their waypoints
on the given latitudes and longitudes by pymap3d."""

from __future__ import annotations

import json
import math
import random
from typing import Any

import geojson
import imcpy
import jsonschema_rs
import numpy as np
import pymap3d
import pytest
import yaml
from fastapi.testclient import TestClient
from fastkml import kml as fastkml
from pydantic import ValidationError

from service.app import create_app
from service.schemas.route import WaypointSpec
from tests.missions.test_mission_exports import QGC_TOP, build_imc, check_keys, moos_blocks

PROBLEM = "application/problem+json"
ORIGIN = {"latitude_deg": 41.52, "longitude_deg": -70.672}
FOUR = [
    {"position": [0.0, 0.0, 10.0]},
    {"position": [90.0, 30.0, 10.0]},
    {"position": [160.0, -20.0, 12.0]},
    {"position": [230.0, 20.0, 12.0], "heading_deg": 0.0},
]


@pytest.fixture(autouse=True)
def _shared_library(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    folder = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    monkeypatch.setenv("AUVPLAN_MANEUVER_CACHE_DIR", str(folder))


def physical(**fields: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "fluid": "viscous",
        "origin": ORIGIN,
        "waypoints": FOUR,
    }
    out.update(fields)
    return out


def reduced(**fields: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
        "waypoints": [
            {"position": [0.0, 0.0, 10.0]},
            {"position": [30.0, 10.0, 10.0]},
            {"position": [50.0, -10.0, 10.0]},
        ],
    }
    out.update(fields)
    return out


def test_a_physical_route_is_planned_and_flown_leg_by_leg(client: TestClient) -> None:
    r = client.post("/v1/missions/route", json=physical())
    assert r.status_code == 200, r.text
    route = r.json()
    assert route["planned"] and not route["needs_refinement"] and not route["looping"]
    assert route["input_units"] == ["rpm", "deg", "deg"]
    legs = route["legs"]
    assert len(legs) == 3
    t = 0.0
    for k, leg in enumerate(legs):
        assert leg["status"] == "planned", leg["reason"]
        assert leg["word"] and {s["kind"] for s in leg["segments"]} == {"trim", "maneuver"}
        closed = leg["verification"]["closed_loop"]
        assert closed["flown"] and closed["robust"]
        nominal = next(c for c in closed["cases"] if c["name"] == "nominal")
        assert nominal["final_position_error_m"] < 0.01  # the plans' tolerance
        # from waypoint k to waypoint k + 1, back to back in time
        assert np.allclose(leg["start"]["position"], FOUR[k]["position"], atol=1e-9)
        assert np.allclose(leg["goal"]["position"], FOUR[k + 1]["position"], atol=1e-9)
        assert leg["t_start_s"] == pytest.approx(t)
        t += leg["duration_s"]
    assert route["total_duration_s"] == pytest.approx(t)
    # the waypoints as passed: positions, the given heading kept, the others chosen
    out = route["waypoints"]
    assert [w["heading_given"] for w in out] == [False, False, False, True]
    assert out[3]["heading_deg"] == pytest.approx(0.0, abs=1e-9)
    for w, given in zip(out, FOUR, strict=True):
        n, e, _ = pymap3d.geodetic2ned(
            w["latitude_deg"], w["longitude_deg"], 0.0, 41.52, -70.672, 0.0
        )
        assert math.hypot(n - given["position"][0], e - given["position"][1]) < 1e-6


def test_a_reduced_model_route_is_rest_to_rest(client: TestClient) -> None:
    r = client.post("/v1/missions/route", json=reduced())
    assert r.status_code == 200, r.text
    route = r.json()
    assert route["planned"], [leg["note"] for leg in route["legs"]]
    assert route["origin"] is None
    for leg in route["legs"]:
        assert leg["word"] is None and all("field" in s for s in leg["segments"])
        assert leg["verification"]["closed_loop"]["flown"]


def test_a_geodetic_route_takes_the_first_waypoint_as_origin(client: TestClient) -> None:
    given = [
        {"latitude_deg": 41.52, "longitude_deg": -70.672, "depth_m": 10.0},
        {"latitude_deg": 41.5208, "longitude_deg": -70.6712, "depth_m": 10.0},
        {"latitude_deg": 41.5214, "longitude_deg": -70.6722, "depth_m": 12.0},
    ]
    r = client.post("/v1/missions/route", json=physical(origin=None, waypoints=given))
    assert r.status_code == 200, r.text
    route = r.json()
    assert route["planned"], route["notes"]
    assert route["origin"] == {"latitude_deg": 41.52, "longitude_deg": -70.672}
    for w, g in zip(route["waypoints"], given, strict=True):
        assert w["latitude_deg"] == pytest.approx(g["latitude_deg"], abs=1e-10)
        assert w["longitude_deg"] == pytest.approx(g["longitude_deg"], abs=1e-10)
        assert w["position"][2] == pytest.approx(g["depth_m"], abs=1e-12)
        n, e, _ = pymap3d.geodetic2ned(g["latitude_deg"], g["longitude_deg"], 0.0, 41.52,
                                       -70.672, 0.0)  # fmt: skip
        assert math.hypot(n - w["position"][0], e - w["position"][1]) < 1e-6


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"waypoints": FOUR[:1]}, "body.waypoints"),
        ({"waypoints": [FOUR[0]] * 101}, "body.waypoints"),
        (
            {
                "origin": None,
                "waypoints": [
                    FOUR[0],
                    {"latitude_deg": 41.5, "longitude_deg": -70.6, "depth_m": 5.0},
                ],
            },
            "body.origin",
        ),  # fmt: skip
        ({"waypoints": [FOUR[0], {"position": [5.0, 0.0, -1.0]}]}, "body.waypoints[1].position"),
        ({"waypoints": [FOUR[0], {"position": [5.0, 0.0, 1e7]}]}, "body.waypoints[1].position[2]"),
        ({"waypoints": [FOUR[0], FOUR[0]]}, "body.waypoints[1]"),
        (
            {"waypoints": [FOUR[0], {"position": [5.0, 0.0, 1.0], "depth_m": 3.0}]},
            "body.waypoints[1]",
        ),
        ({"waypoints": [FOUR[0], {"latitude_deg": 41.5}]}, "body.waypoints[1]"),
        (
            {"waypoints": [FOUR[0], {"position": [5.0, 0.0, 1.0], "heading_deg": 1e9}]},
            "body.waypoints[1].heading_deg",
        ),  # fmt: skip
        ({"cruise_rpm": 1500.0}, "body.cruise_rpm"),  # beyond the 90 % a plan may use
        (
            {
                "limits": None,
                "cruise_rpm": None,
                **{k: v for k, v in reduced().items() if k != "limits"},
            },
            "body.limits",
        ),  # fmt: skip
    ],
)
def test_bad_routes_are_422_naming_the_field(
    client: TestClient, change: dict[str, Any], field: str
) -> None:
    r = client.post("/v1/missions/route", json=physical(**change))
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith(PROBLEM)
    assert r.json()["field"] == field, r.json()


def test_a_nan_is_422(client: TestClient) -> None:
    text = json.dumps(physical()).replace("90.0", "NaN", 1)
    r = client.post(
        "/v1/missions/route", content=text, headers={"content-type": "application/json"}
    )
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "body.waypoints[1].position[0]", r.json()


def test_cruise_rpm_on_a_reduced_model_is_refused(client: TestClient) -> None:
    r = client.post("/v1/missions/route", json=reduced(cruise_rpm=1200.0))
    assert r.status_code == 422 and r.json()["field"] == "body.cruise_rpm", r.json()


def test_a_local_route_without_origin_needs_one_for_its_files(client: TestClient) -> None:
    r = client.post("/v1/exports/routes/path.kml", json=physical(origin=None))
    assert r.status_code == 422
    assert r.json()["field"] == "query.latitude_deg", r.json()
    r = client.post(
        "/v1/exports/routes/path.kml?latitude_deg=41.5&longitude_deg=-70.6", json=physical()
    )
    assert r.status_code == 422  # it has its own
    assert r.json()["field"] == "query.latitude_deg", r.json()


def _geodetic_miss_m(lat: Any, lon: Any, point: dict[str, Any]) -> float:
    """The distance (m) of the nearest of the points ``lat, lon`` from a waypoint given in
    local NED at :data:`ORIGIN`, by pymap3d."""
    n, e, _ = pymap3d.geodetic2ned(np.asarray(lat), np.asarray(lon), 0.0, 41.52, -70.672, 0.0)
    p = point["position"]
    return float(np.min(np.hypot(np.asarray(n) - p[0], np.asarray(e) - p[1])))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    import os

    from service.settings import Settings

    os.environ["AUVPLAN_MANEUVER_CACHE_DIR"] = str(
        tmp_path_factory.getbasetemp().parent / "maneuver-library"
    )
    settings = Settings(
        db_path=tmp_path_factory.mktemp("route-files") / "jobs.sqlite3",
        workers=1,
        plan_workers=0,
        warm_up=False,
        job_time_limit_s=60.0,
    )
    out = {}
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        for name in (
            "mission.plan",
            "moos-waypoints.bhv",
            "imc-plan.json",
            "path.kml",
            "path.geojson",
            "ros-path.yaml",
        ):
            r = c.post(f"/v1/exports/routes/{name}?waypoint_spacing_m=10", json=physical())
            assert r.status_code == 200, (name, r.text)
            out[name] = r.text
    return out


def test_the_route_files_open_and_hold_every_waypoint(files: dict[str, str]) -> None:
    # QGroundControl: the loader's keys; every route waypoint among its NAV_WAYPOINTs
    plan = json.loads(files["mission.plan"])
    check_keys(plan, QGC_TOP)
    items = [i for i in plan["mission"]["items"] if i["command"] == 16]
    lat = [i["params"][4] for i in items]
    lon = [i["params"][5] for i in items]
    for w in FOUR:
        assert _geodetic_miss_m(lat, lon, w) < 1e-3
    # IMC: built and round-tripped by imcpy; its points are north, east offsets
    imc = build_imc(json.loads(files["imc-plan.json"]))
    parsed = imcpy.Packet.deserialize(imcpy.Packet.serialize(imc))
    points = np.array([[p.x, p.y] for p in parsed.maneuvers[0].data.points])
    for w in FOUR:
        assert float(np.min(np.linalg.norm(points - w["position"][:2], axis=1))) < 2e-3
    # KML by fastkml, GeoJSON by the geojson package
    doc = fastkml.KML.from_string(files["path.kml"].encode())
    coords = np.array(next(iter(next(iter(doc.features)).features)).geometry.coords)
    for w in FOUR:
        assert _geodetic_miss_m(coords[:, 1], coords[:, 0], w) < 1e-3
    collection = geojson.loads(files["path.geojson"])
    assert collection.is_valid, collection.errors()
    gj = np.array(json.loads(files["path.geojson"])["features"][0]["geometry"]["coordinates"])
    for w in FOUR:
        assert _geodetic_miss_m(gj[:, 1], gj[:, 0], w) < 1e-3
    # ROS: ENU, x east and y north
    ros = yaml.safe_load(files["ros-path.yaml"])
    xy = np.array([[p["pose"]["position"]["x"], p["pose"]["position"]["y"]] for p in ros["poses"]])
    for w in FOUR:
        east_north = np.array([w["position"][1], w["position"][0]])
        assert float(np.min(np.linalg.norm(xy - east_north, axis=1))) < 1e-6
    # MOOS: the BHV_Waypoint block's fields
    _, waypoint = moos_blocks(files["moos-waypoints.bhv"])
    assert len(waypoint["points"].split(":")) == len(items)


# the WaypointSpec's two forms, said twice: in the model's validator and in its published
# JSON Schema; random objects from valid and null parts judged by both must agree
WAYPOINT_PARTS: dict[str, Any] = {
    "position": [1.0, 2.0, 3.0],
    "latitude_deg": 41.5,
    "longitude_deg": -70.6,
    "depth_m": 4.0,
    "heading_deg": 10.0,
}


def test_the_waypoint_schema_and_model_agree() -> None:
    spec = create_app().openapi()
    schema = {**spec["components"]["schemas"]["WaypointSpec"], "components": spec["components"]}
    validator = jsonschema_rs.validator_for(
        json.loads(json.dumps(schema).replace("#/components/schemas/", "#/components/schemas/"))
    )
    rng = random.Random(7)
    for _ in range(2000):
        body = {}
        for key, value in WAYPOINT_PARTS.items():
            pick = rng.random()
            if pick < 0.4:
                body[key] = value
            elif pick < 0.55:
                body[key] = None
        try:
            WaypointSpec.model_validate(body)
            accepted = True
        except ValidationError:
            accepted = False
        assert validator.is_valid(body) == accepted, body


# a real `auvplan serve` (21 s): the route over HTTP in process is tested above
@pytest.mark.slow
def test_a_route_through_a_live_server(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The route and one of its files from a real ``auvplan serve`` (uvicorn and its
    solver process), as a user runs it."""
    import httpx

    from tests.service.live import LiveServer

    folder = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    db = tmp_path_factory.mktemp("route-live") / "jobs.sqlite3"
    with LiveServer(db, env={"AUVPLAN_MANEUVER_CACHE_DIR": str(folder)}) as live:
        r = httpx.post(f"{live.url}/v1/missions/route", json=physical(), timeout=300.0)
        assert r.status_code == 200, r.text
        route = r.json()
        assert route["planned"] and len(route["legs"]) == 3, route["notes"]
        r = httpx.post(f"{live.url}/v1/exports/routes/path.geojson", json=physical(),
                       timeout=300.0)  # fmt: skip
        assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
        assert geojson.loads(r.text).is_valid
        r = httpx.post(f"{live.url}/v1/missions/route", json=physical(waypoints=FOUR[:1]))
        assert r.status_code == 422 and r.json()["field"] == "body.waypoints"


def test_the_cli_plans_a_route_and_writes_its_file(
    tmp_path: Any, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """``auvplan route request.json`` and ``auvplan export geojson request.json`` as
    processes, on a reduced model's local route (the export at a given origin)."""
    import os
    import subprocess
    import sys

    request = tmp_path / "route.json"
    request.write_text(json.dumps(reduced()))
    env = {
        **os.environ,
        "AUVPLAN_MANEUVER_CACHE_DIR": str(
            tmp_path_factory.getbasetemp().parent / "maneuver-library"
        ),
    }
    out = subprocess.run(
        [sys.executable, "-m", "service.cli", "route", str(request)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    route = json.loads(out.stdout)
    assert route["planned"] and len(route["legs"]) == 2
    out = subprocess.run(
        [sys.executable, "-m", "service.cli", "export", "geojson", str(request),
         "--latitude-deg", "41.52", "--longitude-deg", "-70.672"],
        capture_output=True, text=True, env=env, timeout=600, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    coords = np.array(json.loads(out.stdout)["features"][0]["geometry"]["coordinates"])
    for w in reduced()["waypoints"]:
        assert _geodetic_miss_m(coords[:, 1], coords[:, 0], w) < 1e-3
