"""Every mission export read back by an independent reader of its format.

- QGroundControl ``.plan``: the keys its loader requires, written down from its source
  (see :mod:`missions.exports.qgc_plan`), then the items through pymavlink's mission
  handling (MISSION_ITEM_INT messages into ``MAVWPLoader``, saved and loaded back);
- MOOS-IvP: no reader on PyPI; the block's fields as ``BHV_Waypoint`` parses them
  (``points = x,y:x,y``), the points turned back with pymap3d's ENU;
- IMC: imcpy (DUNE's IMC bindings) builds, validates, serialises and parses the plan;
- KML: fastkml; GeoJSON: the geojson package's validation; ROS: PyYAML and the
  REP 103 frames.

The routes come from a real plan (a turn with reverse surge and sway) and a real
polygon survey in altitude mode."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import geojson
import imcpy
import numpy as np
import pymap3d
import pytest
import yaml
from fastkml import kml as fastkml
from pymavlink import mavutil, mavwp
from scipy.spatial.transform import Rotation

from missions.areas import area_from_geojson
from missions.exports.formats import FORMATS, ExportOptions
from missions.exports.table import TrajectoryTable
from missions.geodesy import GeoOrigin
from missions.lanes import LaneOptions, plan_lanes
from missions.route import Route, route_from_survey, route_from_table
from missions.survey import Survey, SurveyOptions, plan_survey
from models.actuators import coordinate_inputs, torpedo_inputs
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import remus100_paper
from planning.planner import Limits, plan_motion
from tests.missions.test_lanes import ORIGIN, bay_and_island, lonlat_ring


@pytest.fixture(scope="module")
def plan_route() -> Route:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    start = se3_from_parts(np.eye(3), np.array([0.0, 0.0, 10.0]))
    goal = se3_from_parts(euler_zyx_to_rotation(0, 0, math.pi), np.array([0.0, 20.0, 10.0]))
    plan = plan_motion(Plant(vehicle, actuators, "viscous"), start, goal, Limits(2.5, 0.5))
    assert plan.planned
    s = plan.samples
    table = TrajectoryTable(
        s.t_s,
        s.position,
        s.quaternion,
        s.velocity,
        s.controls,
        actuators.names,
        actuators.units,
        breaks_s=tuple(seg.t_start_s for seg in plan.segments[1:]),
    )
    return route_from_table(table, GeoOrigin(41.5, -70.7), spacing_m=5.0, name="plan")


@pytest.fixture(scope="module")
def survey_route() -> Route:
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, range(1, 7))  # fully actuated: every leg exact
    area = area_from_geojson(bay_and_island(), ORIGIN)
    lanes = plan_lanes(
        area, LaneOptions(spacing_m=50.0, angle_deg=0.0, altitude_m=8.0, seafloor_depth_m=40.0)
    )
    survey = plan_survey(Plant(vehicle, actuators, "viscous"), lanes, Limits(1.5, 0.3))
    return route_from_survey(survey, area.origin, spacing_m=10.0)


# an L-shaped area (m, drawn north and east of ORIGIN), 400 m by 300 m
L_SHAPE = [(0, 0), (0, 400), (100, 400), (100, 100), (300, 100), (300, 0), (0, 0)]


@pytest.fixture(scope="module")
def transect_survey() -> tuple[Survey, Route]:
    """An L-shaped survey whose transects (1.6 m/s) are faster than its turns."""
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, range(1, 7))
    feature = {"type": "Polygon", "coordinates": [lonlat_ring(L_SHAPE)]}
    area = area_from_geojson(feature, ORIGIN)
    lanes = plan_lanes(area, LaneOptions(spacing_m=50.0, angle_deg=90.0, depth_m=10.0))
    survey = plan_survey(
        Plant(vehicle, actuators, "viscous"),
        lanes,
        Limits(2.5, 0.5),
        SurveyOptions(average_speed_mps=1.6),
    )
    return survey, route_from_survey(survey, area.origin, spacing_m=10.0)


@pytest.fixture(scope="module")
def l_survey_route(transect_survey: tuple[Survey, Route]) -> Route:
    return transect_survey[1]


ROUTES = ["plan_route", "survey_route"]


def render(route: Route, name: str) -> str:
    return FORMATS[name].render(route)


def geodetic_errors_m(route: Route, lat: Any, lon: Any) -> float:
    ned = pymap3d.geodetic2ned(
        np.asarray(lat),
        np.asarray(lon),
        0.0,
        route.origin.latitude_deg,
        route.origin.longitude_deg,
        0.0,
    )
    return float(
        np.max(np.hypot(ned[0] - route.position_ned[:, 0], ned[1] - route.position_ned[:, 1]))
    )


# -- QGroundControl -------------------------------------------------------------

# written down from QGroundControl's loader (PlanMasterController::loadFromFile,
# JsonHelper::validateExternalQGCJsonFile, MissionController::_loadJsonMissionFileV2,
# MissionItem::load, GeoFenceController::load, RallyPointController::load)
QGC_TOP = {"fileType": str, "version": int, "groundStation": str, "mission": dict,
           "geoFence": dict, "rallyPoints": dict}  # fmt: skip
QGC_MISSION = {"version": int, "firmwareType": int, "plannedHomePosition": list, "items": list}
QGC_ITEM = {"type": str, "command": int, "frame": int, "params": list, "autoContinue": bool}


def check_keys(obj: dict[str, Any], required: dict[str, type]) -> None:
    for key, kind in required.items():
        assert key in obj, f"QGC requires {key}"
        assert isinstance(obj[key], kind), f"{key} must be {kind.__name__}"


@pytest.mark.parametrize("which", ROUTES)
def test_qgc_plan_has_what_the_loader_requires(which: str, request: pytest.FixtureRequest) -> None:
    route: Route = request.getfixturevalue(which)
    doc = json.loads(render(route, "mission.plan"))
    check_keys(doc, QGC_TOP)
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    mission = doc["mission"]
    check_keys(mission, QGC_MISSION)
    assert mission["version"] == 2 and len(mission["plannedHomePosition"]) == 3
    assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"]["version"] == 2
    assert isinstance(doc["rallyPoints"]["points"], list)
    waypoints = []
    for item in mission["items"]:
        check_keys(item, QGC_ITEM)
        assert item["type"] == "SimpleItem" and len(item["params"]) == 7
        assert all(p is None or isinstance(p, int | float) for p in item["params"])
        if item["command"] == mavutil.mavlink.MAV_CMD_NAV_WAYPOINT:
            assert item["frame"] == mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
            assert item["Altitude"] == item["params"][6]
            waypoints.append(item["params"][4:7])
        else:
            assert item["command"] == mavutil.mavlink.MAV_CMD_DO_CHANGE_SPEED
            assert item["params"][1] > 0
    assert [i["doJumpId"] for i in mission["items"]] == list(range(1, len(mission["items"]) + 1))
    lat, lon, alt = np.array(waypoints, dtype=float).T
    assert len(lat) == len(route.t_s)
    assert geodetic_errors_m(route, lat, lon) < 1e-3  # 1e-9 deg of rounding: 0.1 mm
    # depth as a negative altitude relative to home at the surface (ArduSub)
    assert np.allclose(alt, -route.position_ned[:, 2], atol=1e-3)


@pytest.mark.parametrize("which", ROUTES)
def test_qgc_items_survive_pymavlink_mission_handling(
    which: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    route: Route = request.getfixturevalue(which)
    doc = json.loads(render(route, "mission.plan"))
    home = doc["mission"]["plannedHomePosition"]
    loader = mavwp.MAVWPLoader()
    mav = mavutil.mavlink
    loader.add(mav.MAVLink_mission_item_message(
        0, 0, 0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
        home[0], home[1], home[2]))  # fmt: skip
    for seq, item in enumerate(doc["mission"]["items"], start=1):
        p = [math.nan if v is None else float(v) for v in item["params"]]
        loader.add(mav.MAVLink_mission_item_message(
            0, 0, seq, item["frame"], item["command"], 0, int(item["autoContinue"]),
            p[0], p[1], p[2], p[3], p[4], p[5], p[6]))  # fmt: skip
    path = tmp_path / "mission.waypoints"
    loader.save(str(path))
    again = mavwp.MAVWPLoader()
    assert again.load(str(path)) == len(doc["mission"]["items"]) + 1
    points = [
        again.wp(k)
        for k in range(1, again.count())
        if again.wp(k).command == mav.MAV_CMD_NAV_WAYPOINT
    ]
    assert len(points) == len(route.t_s)
    lat = np.array([w.x for w in points])
    lon = np.array([w.y for w in points])
    # pymavlink writes 6 decimals of a degree (0.11 m of latitude): measured 0.04 m
    assert geodetic_errors_m(route, lat, lon) < 0.1
    assert np.allclose([w.z for w in points], -route.position_ned[:, 2], atol=1e-3)
    assert all(w.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT for w in points)


# QGroundControl's association of a DO command with the mission: a DO item belongs to
# the NAV item before it (ArduPilot and PX4 run it once that waypoint is reached, and
# QGC's SpeedSection folds a DO_CHANGE_SPEED into the item before it), so the speed in
# force on the leg from NAV item k to NAV item k+1 is the last DO_CHANGE_SPEED between
# them, else the one in force before
def commanded_leg_speeds(items: list[dict[str, Any]]) -> list[float]:
    speeds: list[float] = []
    current = math.nan
    seen_nav = False
    for item in items:
        if item["command"] == mavutil.mavlink.MAV_CMD_NAV_WAYPOINT:
            if seen_nav:
                speeds.append(current)  # the leg into this waypoint
            seen_nav = True
        elif item["command"] == mavutil.mavlink.MAV_CMD_DO_CHANGE_SPEED:
            current = float(item["params"][1])
    return speeds


@pytest.mark.parametrize("which", [*ROUTES, "l_survey_route"])
def test_qgc_speed_commands_apply_to_the_leg_they_are_planned_for(
    which: str, request: pytest.FixtureRequest
) -> None:
    route: Route = request.getfixturevalue(which)
    doc = json.loads(render(route, "mission.plan"))
    commanded = np.array(commanded_leg_speeds(doc["mission"]["items"]))
    # the plan's own mean speed of each leg: its length over the planned time
    planned = np.linalg.norm(np.diff(route.position_ned, axis=0), axis=1) / np.diff(route.t_s)
    assert len(commanded) == len(planned)
    assert np.all(np.isfinite(commanded))  # the first leg already has its speed
    # a command is written where the speed changes by more than 10 %
    assert np.all(np.abs(commanded - planned) <= 0.10 * commanded + 1e-3), (
        f"{int(np.sum(np.abs(commanded - planned) > 0.10 * commanded + 1e-3))} of "
        f"{len(planned)} legs commanded another leg's speed"
    )


def test_survey_transects_are_commanded_their_planned_speed(
    transect_survey: tuple[Survey, Route],
) -> None:
    survey, route = transect_survey
    doc = json.loads(render(route, "mission.plan"))
    commanded = commanded_leg_speeds(doc["mission"]["items"])
    path = json.loads(render(route, "path.geojson"))["features"][0]
    speeds_geojson = path["properties"]["speeds_mps"]
    # the transects' speeds from the survey's legs (length over planned duration)
    checked = 0
    for leg in survey.legs:
        if leg.kind != "transect":
            continue
        a = leg.plan.start_pose[:3, 3]
        b = leg.plan.goal_pose[:3, 3]
        speed = float(np.linalg.norm(b - a)) / leg.plan.total_duration_s
        k = int(np.argmin(np.linalg.norm(route.position_ned - a, axis=1)))
        assert np.linalg.norm(route.position_ned[k + 1] - b) < 1e-6  # a transect: two ends
        assert commanded[k] == pytest.approx(speed, rel=1e-3)
        # GeoJSON: the speed of the stretch leading to a vertex, so the lane's end
        assert speeds_geojson[k + 1] == pytest.approx(speed, rel=1e-3)
        checked += 1
    assert checked == sum(leg.kind == "transect" for leg in survey.legs) >= 3
    # MOOS and IMC take one speed: the waypoints' path length over the survey's duration
    length = float(np.sum(np.linalg.norm(np.diff(route.position_ned, axis=0), axis=1)))
    moos = re.search(r"\n\s*speed\s*=\s*(\S+)", render(route, "moos-waypoints.bhv"))
    assert moos is not None
    assert float(moos.group(1)) == pytest.approx(length / survey.total_duration_s, abs=1e-3)
    imc = json.loads(render(route, "imc-plan.json"))["maneuvers"][0]["data"]
    assert imc["speed"] == pytest.approx(length / survey.total_duration_s, abs=1e-3)


# -- MOOS-IvP -------------------------------------------------------------------


def utm_kruger(lat_deg: Any, lon_deg: Any, zone: int) -> tuple[Any, Any]:
    """UTM easting and northing (m, northern false origin) by Krueger's series to third
    order in the third flattening n (Karney 2011, eqs. 7-11; under a millimetre within a
    zone): written out here, independent of PROJ."""
    a, f, k0 = 6378137.0, 1 / 298.257223563, 0.9996
    n = f / (2 - f)
    big_a = a / (1 + n) * (1 + n**2 / 4 + n**4 / 64)
    alpha = [n / 2 - 2 * n**2 / 3 + 5 * n**3 / 16, 13 * n**2 / 48 - 3 * n**3 / 5, 61 * n**3 / 240]
    phi = np.radians(np.asarray(lat_deg, float))
    dlam = np.radians(np.asarray(lon_deg, float) - (6 * zone - 183))
    c = 2 * math.sqrt(n) / (1 + n)
    t = np.sinh(np.arctanh(np.sin(phi)) - c * np.arctanh(c * np.sin(phi)))
    xi = np.arctan2(t, np.cos(dlam))
    eta = np.arctanh(np.sin(dlam) / np.sqrt(1 + t**2))
    east = eta + sum(
        al * np.cos(2 * j * xi) * np.sinh(2 * j * eta) for j, al in enumerate(alpha, 1)
    )
    north = xi + sum(
        al * np.sin(2 * j * xi) * np.cosh(2 * j * eta) for j, al in enumerate(alpha, 1)
    )
    return 500_000.0 + k0 * big_a * east, k0 * big_a * north


def moos_blocks(text: str) -> tuple[dict[str, str], dict[str, str]]:
    blocks = dict(re.findall(r"Behavior = (\w+)\s*\{(.*?)\}", text, flags=re.S))
    assert set(blocks) == {"BHV_Waypoint", "BHV_ConstantDepth"}
    fields = dict(
        (k.strip(), v.strip())
        for k, v in (
            line.split("=", 1) for line in blocks["BHV_Waypoint"].splitlines() if "=" in line
        )
    )
    return blocks, fields


def moos_origin(text: str) -> tuple[float, float]:
    lat0 = float(re.search(r"LatOrigin\s*=\s*(\S+)", text).group(1))  # type: ignore[union-attr]
    lon0 = float(re.search(r"LongOrigin\s*=\s*(\S+)", text).group(1))  # type: ignore[union-attr]
    return lat0, lon0


@pytest.mark.parametrize("which", [*ROUTES, "l_survey_route"])
def test_moos_points_are_on_the_utm_grid_of_the_origin(
    which: str, request: pytest.FixtureRequest
) -> None:
    route: Route = request.getfixturevalue(which)
    text = render(route, "moos-waypoints.bhv")  # the default: UTM, as MOOS-IvP builds
    blocks, fields = moos_blocks(text)
    assert {"name", "pwt", "speed", "points", "capture_radius"} <= set(fields)
    xy = np.array([[float(c) for c in p.split(",")] for p in fields["points"].split(":")])
    lat0, lon0 = moos_origin(text)
    assert (lat0, lon0) == pytest.approx((route.origin.latitude_deg, route.origin.longitude_deg))
    zone = int(math.floor((lon0 + 180) / 6)) + 1
    assert f"grid: UTM zone {zone}N" in text
    # LatLong2LocalUTM: the waypoint's UTM position less the origin's
    geo = route.geodetic
    e, n = utm_kruger(geo[:, 0], geo[:, 1], zone)
    e0, n0 = utm_kruger(lat0, lon0, zone)
    assert np.max(np.hypot(xy[:, 0] - (e - e0), xy[:, 1] - (n - n0))) < 0.05  # 5 mm rounding
    # the tangent plane's (east, north) is not that grid (meridian convergence, scale)
    off = np.hypot(xy[:, 0] - route.position_ned[:, 1], xy[:, 1] - route.position_ned[:, 0])
    reach = np.max(np.hypot(route.position_ned[:, 0], route.position_ned[:, 1]))
    assert np.max(off) > 0.01 * reach  # measured 1.4 % of the distance from the origin
    assert float(fields["speed"]) == pytest.approx(route.mean_speed_mps, abs=1e-3)
    depth = float(re.search(r"depth\s*=\s*(\S+)", blocks["BHV_ConstantDepth"]).group(1))  # type: ignore[union-attr]
    assert depth == pytest.approx(float(np.median(route.position_ned[:, 2])), abs=0.01)


@pytest.mark.parametrize("which", ROUTES)
def test_moos_local_grid_is_the_tangent_plane(which: str, request: pytest.FixtureRequest) -> None:
    route: Route = request.getfixturevalue(which)
    text = FORMATS["moos-waypoints.bhv"].render(route, ExportOptions(moos_grid="local"))
    assert "grid: local tangent plane" in text
    _, fields = moos_blocks(text)
    xy = np.array([[float(c) for c in p.split(",")] for p in fields["points"].split(":")])
    lat0, lon0 = moos_origin(text)
    # x east, y north of the origin: back to latitude and longitude by pymap3d's ENU
    lat, lon, _ = pymap3d.enu2geodetic(xy[:, 0], xy[:, 1], 0.0, lat0, lon0, 0.0)
    assert geodetic_errors_m(route, lat, lon) < 0.02  # 1 cm rounding; 12 mm drop at 10 km


def test_moos_utm_in_the_southern_hemisphere_and_near_a_zone_edge() -> None:
    # the origin's zone is kept for every point, even past the zone's edge (as MOOS does)
    for lat0, lon0 in ((-33.9, 18.4), (41.5, -72.01)):
        position = np.array([[0.0, 0.0, 5.0], [800.0, -600.0, 5.0], [-500.0, 900.0, 5.0]])
        t = np.array([0.0, 1000.0, 2000.0])
        table = TrajectoryTable.from_lists(t, position, None, None, None, [])
        route = route_from_table(table, GeoOrigin(lat0, lon0))
        text = render(route, "moos-waypoints.bhv")
        zone = int(math.floor((lon0 + 180) / 6)) + 1
        assert f"UTM zone {zone}{'S' if lat0 < 0 else 'N'}" in text
        _, fields = moos_blocks(text)
        xy = np.array([[float(c) for c in p.split(",")] for p in fields["points"].split(":")])
        geo = route.geodetic
        e, n = utm_kruger(geo[:, 0], geo[:, 1], zone)
        e0, n0 = utm_kruger(lat0, lon0, zone)
        assert np.max(np.hypot(xy[:, 0] - (e - e0), xy[:, 1] - (n - n0))) < 0.05


# -- IMC ------------------------------------------------------------------------

IMC_ENUMS = {"z_units": imcpy.ZUnits, "speed_units": imcpy.SpeedUnits}


def build_imc(obj: dict[str, Any]) -> Any:
    """An imcpy message from the JSON: imcpy refuses unknown fields and wrong types."""
    message = getattr(imcpy, obj["abbrev"])()
    for key, value in obj.items():
        if key == "abbrev":
            continue
        if isinstance(value, list):
            target = getattr(message, key)
            for member in value:
                target.append(build_imc(member))
        elif isinstance(value, dict):
            setattr(message, key, build_imc(value))
        elif key in IMC_ENUMS:
            setattr(message, key, IMC_ENUMS[key](value))
        else:
            setattr(message, key, value)
    return message


@pytest.mark.parametrize("which", ROUTES)
def test_imc_plan_parses_with_imcpy(which: str, request: pytest.FixtureRequest) -> None:
    route: Route = request.getfixturevalue(which)
    doc = json.loads(render(route, "imc-plan.json"))
    plan = build_imc(doc)
    parsed = imcpy.Packet.deserialize(imcpy.Packet.serialize(plan))
    assert parsed.msg_name == "PlanSpecification" and parsed.start_man_id == "1"
    maneuver = parsed.maneuvers[0]
    assert maneuver.maneuver_id == "1"
    follow = maneuver.data
    assert follow.msg_name == "FollowPath"
    assert math.degrees(follow.lat) == pytest.approx(route.origin.latitude_deg, abs=1e-9)
    assert math.degrees(follow.lon) == pytest.approx(route.origin.longitude_deg, abs=1e-9)
    expected = imcpy.ZUnits.DEPTH if route.altitude_m is None else imcpy.ZUnits.ALTITUDE
    assert follow.z_units == expected and follow.speed_units == imcpy.SpeedUnits.METERS_PS
    points = list(follow.points)
    assert len(points) == len(route.t_s)
    xy = np.array([[p.x, p.y] for p in points])
    assert np.max(np.abs(xy - route.position_ned[:, :2])) < 2e-3  # fp32, 1 mm rounding
    z = route.position_ned[:, 2] if route.altitude_m is None else route.altitude_m
    assert np.allclose([follow.z + p.z for p in points], z, atol=2e-3)


# -- KML, GeoJSON, ROS ------------------------------------------------------------


@pytest.mark.parametrize("which", ROUTES)
def test_kml_reads_back_with_fastkml(which: str, request: pytest.FixtureRequest) -> None:
    route: Route = request.getfixturevalue(which)
    doc = fastkml.KML.from_string(render(route, "path.kml").encode())
    document = next(iter(doc.features))
    placemarks = list(document.features)
    path = placemarks[0]
    assert path.name == "path"
    mode = path.kml_geometry.altitude_mode.value
    coords = np.array(path.geometry.coords)
    assert geodetic_errors_m(route, coords[:, 1], coords[:, 0]) < 1e-3
    if route.altitude_m is None:
        assert mode == "absolute"
        assert np.allclose(coords[:, 2], -route.position_ned[:, 2], atol=1e-3)
    else:
        assert mode == "relativeToSeaFloor"
        assert np.allclose(coords[:, 2], route.altitude_m, atol=1e-3)
    assert [p.name for p in placemarks[1:]] == ["start", "end"]


@pytest.mark.parametrize("which", ROUTES)
def test_geojson_is_valid_and_keeps_depth_out_of_the_coordinates(
    which: str, request: pytest.FixtureRequest
) -> None:
    route: Route = request.getfixturevalue(which)
    text = render(route, "path.geojson")
    collection = geojson.loads(text)
    assert collection.is_valid, collection.errors()
    assert collection["features"][0]["geometry"].is_valid
    path = json.loads(text)["features"][0]  # geojson rounds to 6 decimals: read the values raw
    coords = np.array(path["geometry"]["coordinates"])
    assert coords.shape == (len(route.t_s), 2)  # no ellipsoidal height
    props = path["properties"]
    assert np.allclose(props["depths_m"], route.position_ned[:, 2], atol=1e-3)
    assert len(props["times_s"]) == len(props["speeds_mps"]) == len(coords)
    assert props["z_mode"] == route.z_mode
    if route.altitude_m is not None:
        assert np.allclose(props["altitudes_m"], route.altitude_m, atol=1e-3)
    assert geodetic_errors_m(route, coords[:, 1], coords[:, 0]) < 1e-3


@pytest.mark.parametrize("which", ROUTES)
def test_ros_path_is_enu_with_flu_orientations(which: str, request: pytest.FixtureRequest) -> None:
    route: Route = request.getfixturevalue(which)
    text = render(route, "ros-path.yaml")
    assert "ENU (REP 103)" in text.splitlines()[1]
    doc = yaml.safe_load(text)
    assert doc["header"]["frame_id"] == "map"
    poses = doc["poses"]
    assert len(poses) == len(route.t_s)
    xyz = np.array([[p["pose"]["position"][k] for k in "xyz"] for p in poses])
    north, east, depth = route.position_ned.T
    assert np.allclose(xyz, np.column_stack([east, north, -depth]), atol=1e-3)
    stamps = [p["header"]["stamp"]["sec"] + 1e-9 * p["header"]["stamp"]["nanosec"] for p in poses]
    assert np.allclose(stamps, route.t_s - route.t_s[0], atol=1e-6)
    for p, q in zip(poses, route.quaternion, strict=True):
        o = p["pose"]["orientation"]
        ros = Rotation.from_quat([o["x"], o["y"], o["z"], o["w"]])
        ned = Rotation.from_quat([q[1], q[2], q[3], q[0]])  # (w, x, y, z) body FRD to NED
        # REP 103: yaw in ENU is measured from east towards north: 90 deg - NED yaw
        yaw_enu = ros.as_euler("ZYX")[0]
        yaw_ned = ned.as_euler("ZYX")[0]
        assert math.cos(yaw_enu - (math.pi / 2 - yaw_ned)) == pytest.approx(1.0, abs=1e-9)
        # and the body's forward axis is the same line in space
        fwd_enu = ros.apply([1.0, 0.0, 0.0])
        fwd_ned = ned.apply([1.0, 0.0, 0.0])
        assert np.allclose(fwd_enu, [fwd_ned[1], fwd_ned[0], -fwd_ned[2]], atol=1e-9)


def test_imc_timeout_is_capped_with_a_note() -> None:
    t = np.linspace(0.0, 40_000.0, 401)  # an 11 h straight run
    position = np.column_stack([0.5 * t, 0 * t, np.full_like(t, 20.0)])
    table = TrajectoryTable.from_lists(t, position, None, None, None, [])
    route = route_from_table(table, GeoOrigin(41.5, -70.7))
    doc = json.loads(render(route, "imc-plan.json"))
    follow = doc["maneuvers"][0]["data"]
    assert follow["timeout"] == 65_535  # IMC's uint16; imcpy refuses more
    assert "uint16" in doc["description"]
    assert build_imc(doc).maneuvers[0].data.timeout == 65_535
