"""Routes through waypoints (``missions.waypoint_route``) against independent truths:

- on the physical REMUS 100 (``remus100-fins``): every leg planned and flown in closed
  loop, each leg's reference from its waypoint to the next, the legs joined, and each
  leg flown with its own gains by an independent closed loop (the law in numpy at
  20 Hz, DOP853 on the dynamics) ending on its waypoint within the plans' tolerance
  (1 cm);
- the headings chosen along the bisector of the legs, computed here by vector sums;
- a waypoint too close for the turn: flown past (the path leaves the waypoint by more
  than the turn radius) and rejoined, with a note; the others not flagged;
- on a reduced model (``torpedo-surge-rudder``): rest-to-rest legs, each flown by
  Kirchhoff's equations (``tests.oracles.fly_closed_loop``) onto its waypoint;
- geodetic waypoints: converted at the first one, and the files' waypoints back on the
  given latitudes and longitudes (pymap3d, not ``missions.geodesy``) to a millimetre;
- the six files of a route read by the readers of the survey exports' tests
  (``tests/missions/test_mission_exports.py``: QGroundControl's loader keys and
  pymavlink, imcpy, fastkml, geojson, PyYAML).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import tests.missions.test_mission_exports as exports_tests
from missions.geodesy import GeoOrigin
from missions.waypoint_route import (
    GeodeticWaypoint,
    KinematicRouteOptions,
    Waypoint,
    WaypointRoute,
    chosen_courses,
    local_waypoints,
    mission_route,
    plan_kinematic_route,
    plan_physical_route,
)
from models.actuators import torpedo_inputs
from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx, se3_distance
from models.vehicle import ModelError, remus100_paper
from planning.maneuvers.library import LibraryOptions, maneuver_library
from planning.maneuvers.planner import PhysicalPlan
from planning.planner import Limits
from tests.oracles import fly_closed_loop

ORIGIN = GeoOrigin(41.52, -70.672)
FOUR = [
    Waypoint((0.0, 0.0, 10.0)),
    Waypoint((90.0, 30.0, 10.0)),
    Waypoint((160.0, -20.0, 12.0)),  # 2 m deeper: a dive in the leg
    Waypoint((230.0, 20.0, 12.0), heading_rad=0.0),  # a heading given
]


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(remus100_vehicle(), remus100_actuators("remus100-fins"), "viscous")


@pytest.fixture(scope="module")
def library(plant: Plant, tmp_path_factory: pytest.TempPathFactory) -> Any:
    # the workers' shared cache folder (tests/planning/test_maneuvers.py's); the library
    # is then in memory for the planner
    folder: Path = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    return maneuver_library(plant, LibraryOptions(), cache_dir=folder)


@pytest.fixture(scope="module")
def four(plant: Plant, library: Any) -> WaypointRoute:
    return plan_physical_route(plant, FOUR)


CONTROL_PERIOD_S = 0.05  # the independent flight's command period: a 20 Hz autopilot


def _fly(plant: Plant, controller: Any, duration_s: float) -> np.ndarray:
    """The closed loop by DOP853 with the law evaluated in numpy
    (``TrackingController.command``, not the tracking module's CVODES or compiled
    flights), its command held over each :data:`CONTROL_PERIOD_S` as an autopilot runs
    it: the state ``duration_s`` after the start.  (``tests.planning.test_maneuvers``
    holds it over each reference sample instead: 1 s on a straight dive's samples, which
    left a 2 m dive leg 1.5 cm off, the hold's error, not the plan's.)"""
    evaluate = plant.dynamics.evaluator()
    ref = controller.reference
    steps = int(math.floor((duration_s - ref.t_s[0]) / CONTROL_PERIOD_S + 1e-9))
    times = ref.t_s[0] + CONTROL_PERIOD_S * np.arange(steps + 1)
    if times[-1] < duration_s - 1e-9:
        times = np.append(times, duration_s)  # ends at duration_s exactly
    x = ref.states[0].copy()
    for a, b in zip(times[:-1], times[1:], strict=True):
        u = controller.command(float(a), x)
        step = solve_ivp(
            lambda t, y, u=u: evaluate(y, u, np.zeros(3)),
            (a, b),
            x,
            method="DOP853",
            rtol=1e-10,
            atol=1e-10,
        )
        x = step.y[:, -1]
        x[3:7] /= np.linalg.norm(x[3:7])
    return x


def _bisector_deg(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    u = (b - a)[:2] / np.linalg.norm((b - a)[:2])
    w = (c - b)[:2] / np.linalg.norm((c - b)[:2])
    s = u + w
    return math.degrees(math.atan2(s[1], s[0]))


def test_a_physical_route_through_four_waypoints_is_flown_onto_each(plant, library, four):
    assert four.planned, four.notes
    assert len(four.legs) == 3
    velocity = library.velocity_ned_mps("straight")
    drift = math.atan2(float(velocity[1]), float(velocity[0]))
    p = [np.array(w.position_ned) for w in FOUR]

    # the room kept at the first waypoint (the corner after it turns to port): 1.25 times
    # the gentle turn blocks' least turn, from their maneuvers' samples
    def yaw(x: np.ndarray) -> float:
        return math.degrees(rotation_to_euler_zyx(quaternion_to_rotation(x[3:7]))[2])

    least = []
    for side in ("gentle port", "gentle starboard"):
        turn = 0.0
        for pair in (("straight", side), (side, "straight")):
            states = library.maneuver(*pair).trajectory.states
            turn += yaw(states[-1]) - yaw(states[0])
        least.append(abs(turn))
    room = 1.25 * min(least)  # gentle starboard's: 12.2 deg (port 12.7)
    assert room == pytest.approx(15.3, abs=0.1)
    courses = [
        math.degrees(math.atan2(*(p[1] - p[0])[1::-1])) + room,
        _bisector_deg(p[0], p[1], p[2]),  # corners of 54 and 65 deg: their bisectors
        _bisector_deg(p[1], p[2], p[3]),
    ]
    for k, leg in enumerate(four.legs):
        plan = leg.plan
        assert isinstance(plan, PhysicalPlan) and plan.planned, plan.reason
        verification = plan.tracking_verification
        assert verification is not None and verification.flown and verification.robust
        assert not leg.loops and not leg.needs_refinement
        # the reference from waypoint k to waypoint k + 1 (the composition: 1e-8 m)
        s = plan.samples
        assert np.linalg.norm(s.position[0] - p[k]) < 1e-9
        assert np.linalg.norm(s.position[-1] - p[k + 1]) < 1e-6
        # the heading the leg starts with: the bisector's course less the drift
        heading = math.degrees(float(rotation_to_euler_zyx(plan.start_pose[:3, :3])[2]))
        assert heading == pytest.approx(courses[k] - math.degrees(drift), abs=1e-9)
        # the next leg starts where this one ends, in the same state (the straight trim)
        if k + 1 < len(four.legs):
            after = four.legs[k + 1].plan.samples.states[0]
            assert np.max(np.abs(s.states[-1] - after)) < 1e-6
            assert four.legs[k + 1].t_start_s == pytest.approx(
                leg.t_start_s + plan.total_duration_s
            )
    # the last waypoint's heading as given
    end = four.legs[-1].plan.goal_pose
    assert float(rotation_to_euler_zyx(end[:3, :3])[2]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_each_leg_flies_onto_its_waypoint_in_an_independent_closed_loop(plant, four, k):
    plan = four.legs[k].plan
    assert isinstance(plan, PhysicalPlan) and plan.tracking is not None
    t_end = float(plan.samples.t_s[-1])
    x = _fly(plant, plan.tracking, t_end + 2.0)
    goal = plan.samples.states[-1]
    # judged as the plans are: against the goal run on for 2 s along the straight run
    run_on = Rotation.from_quat(goal[3:7], scalar_first=True).apply(goal[7:10]) * 2.0
    miss = float(np.linalg.norm(x[0:3] - (np.array(FOUR[k + 1].position_ned) + run_on)))
    assert miss < 0.01, miss  # the plans' goal tolerance


def test_a_waypoint_too_close_for_the_turn_is_flown_past_and_rejoined(plant, library):
    points = [
        Waypoint((0.0, 0.0, 10.0)),
        Waypoint((100.0, 0.0, 10.0)),
        Waypoint((104.0, 6.0, 10.0)),  # 7.2 m on, 56 deg aside: the turn's radius is 10 m
    ]
    route = plan_physical_route(plant, points)
    assert route.planned, route.notes
    first, second = route.legs
    assert not first.loops
    assert second.loops and "flies past it and rejoins it" in second.note
    assert any("fly past their goal waypoint" in n for n in route.notes)
    # past: the path goes further from the waypoint than the turn's radius; rejoined:
    # it ends on it
    radius = min(library.trims[s].radius_m for s in ("port", "starboard"))
    s = second.plan.samples
    goal = np.array(points[2].position_ned)
    assert np.max(np.linalg.norm(s.position - goal, axis=1)) > radius
    assert np.linalg.norm(s.position[-1] - goal) < 1e-6


def test_a_reduced_model_route_is_rest_to_rest_onto_each_waypoint():
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    plant = Plant(vehicle, actuators, "viscous")
    points = [
        Waypoint((0.0, 0.0, 10.0)),
        Waypoint((30.0, 10.0, 10.0)),
        Waypoint((50.0, -10.0, 10.0)),
    ]
    route = plan_kinematic_route(
        plant, points, KinematicRouteOptions(limits=Limits(2.5, 0.5), segment_budget=5)
    )
    assert route.planned, [leg.note for leg in route.legs]
    for k, leg in enumerate(route.legs):
        plan = leg.plan
        assert not isinstance(plan, PhysicalPlan)
        assert np.linalg.norm(plan.goal_pose[:3, 3] - np.array(points[k + 1].position_ned)) == 0
        # at rest at both ends
        v = plan.samples.velocity
        assert np.max(np.abs(v[0])) < 1e-12 and np.max(np.abs(v[-1])) < 1e-9
        assert plan.tracking is not None and plan.tracking_verification is not None
        tolerance = plan.tracking_verification.tolerance
        final, xi = fly_closed_loop(
            vehicle.metric, vehicle.drag, actuators.fields, plan.tracking, plan.start_pose
        )
        dp, da = se3_distance(final, plan.goal_pose)
        assert dp < tolerance.position_m and da < tolerance.attitude_rad, (k, dp, da)


def test_headings_chosen_along_the_bisector():
    points = [
        Waypoint((0.0, 0.0, 5.0)),
        Waypoint((10.0, 0.0, 5.0)),
        Waypoint((10.0, 10.0, 5.0)),
        Waypoint((10.0, 10.0, 8.0)),  # straight below: no direction of its own
        Waypoint((0.0, 10.0, 8.0)),
        Waypoint((10.0, 10.0, 8.0)),  # a reversal: the incoming direction
    ]
    got = [math.degrees(c) for c in chosen_courses(points)]
    # the waypoint below takes the leg before's direction (90 deg) for the leg after
    # it; the reversal turns to starboard of the incoming direction (180 + 90 deg)
    assert got == pytest.approx([0.0, 45.0, 90.0, 135.0, -90.0, 0.0], abs=1e-12)


def test_headings_at_gentle_corners_keep_room_for_the_turns():
    # room 20 deg: a corner of 30 deg (under 40) and the ends are turned 20 deg outside,
    # a corner of 90 deg takes the bisector
    p = [(0.0, 0.0), (100.0, 0.0), (200.0, 100.0 * math.tan(math.radians(30.0)))]
    p.append((p[-1][0], p[-1][1] + 100.0))
    points = [Waypoint((n, e, 10.0)) for n, e in p]
    got = [math.degrees(c) for c in chosen_courses(points, math.radians(20.0))]
    assert got == pytest.approx([-20.0, -20.0, 60.0, 110.0], abs=1e-9)


def test_geodetic_waypoints_convert_at_the_first_and_export_back_onto_themselves(plant, library):
    given = [
        GeodeticWaypoint(41.52, -70.672, 10.0),
        GeodeticWaypoint(41.5208, -70.6712, 10.0),
        GeodeticWaypoint(41.5214, -70.6722, 12.0),
    ]
    local, origin = local_waypoints(given, None)
    assert origin is not None and (origin.latitude_deg, origin.longitude_deg) == (41.52, -70.672)
    # the first at the origin; the others where pymap3d's tangent plane puts them
    for g, w in zip(given, local, strict=True):
        n, e, _ = pymap3d.geodetic2ned(g.latitude_deg, g.longitude_deg, 0.0, 41.52, -70.672, 0.0)
        assert np.allclose(w.position_ned, (n, e, g.depth_m), atol=1e-6)
    route = plan_physical_route(plant, local)
    assert route.planned, route.notes
    files = mission_route(route, origin)
    # every given waypoint is a waypoint of the files, at its latitude and longitude
    lat, lon, depth = files.geodetic.T
    for g in given:
        n, e, _ = pymap3d.geodetic2ned(lat, lon, 0.0, g.latitude_deg, g.longitude_deg, 0.0)
        nearest = int(np.argmin(np.hypot(n, e)))
        assert float(np.hypot(n[nearest], e[nearest])) < 1e-3
        assert depth[nearest] == pytest.approx(g.depth_m, abs=1e-6)


def test_mixed_waypoints_need_an_origin():
    points = [Waypoint((0.0, 0.0, 10.0)), GeodeticWaypoint(41.52, -70.672, 10.0)]
    with pytest.raises(ModelError) as error:
        local_waypoints(points, None)
    assert error.value.field == "origin"
    local, origin = local_waypoints(points, ORIGIN)
    assert origin == ORIGIN and np.allclose(local[1].position_ned, (0.0, 0.0, 10.0), atol=1e-6)


@pytest.mark.parametrize(
    ("points", "field"),
    [
        ([Waypoint((0.0, 0.0, 10.0))], "waypoints"),
        ([Waypoint((0.0, 0.0, 10.0)), Waypoint((math.nan, 0.0, 10.0))], "waypoints[1].position"),
        ([Waypoint((0.0, 0.0, 10.0)), Waypoint((0.0, 0.0, 10.0))], "waypoints[1]"),
        (
            [Waypoint((0.0, 0.0, 10.0)), Waypoint((5.0, 0.0, 10.0), heading_rad=math.inf)],
            "waypoints[1].heading_deg",
        ),
    ],
)
def test_bad_waypoints_name_the_field(plant, points, field):
    with pytest.raises(ModelError) as error:
        plan_physical_route(plant, points)
    assert error.value.field == field


class _Given:
    """The ``request`` the survey exports' tests take: ``getfixturevalue`` gives the
    route's files."""

    def __init__(self, route: Any) -> None:
        self.route = route

    def getfixturevalue(self, _: str) -> Any:
        return self.route


@pytest.fixture(scope="module")
def four_files(four: WaypointRoute) -> Any:
    return mission_route(four, ORIGIN, spacing_m=10.0)


@pytest.mark.parametrize(
    "check",
    [
        "test_qgc_plan_has_what_the_loader_requires",
        "test_qgc_speed_commands_apply_to_the_leg_they_are_planned_for",
        "test_moos_points_are_on_the_utm_grid_of_the_origin",
        "test_moos_local_grid_is_the_tangent_plane",
        "test_imc_plan_parses_with_imcpy",
        "test_kml_reads_back_with_fastkml",
        "test_geojson_is_valid_and_keeps_depth_out_of_the_coordinates",
        "test_ros_path_is_enu_with_flu_orientations",
    ],
)
def test_the_route_files_open_in_the_survey_exports_readers(four_files, check):
    getattr(exports_tests, check)("route", _Given(four_files))


def test_the_route_mission_plan_survives_pymavlink(four_files, tmp_path):
    exports_tests.test_qgc_items_survive_pymavlink_mission_handling(
        "route", _Given(four_files), tmp_path
    )


def test_the_files_keep_every_waypoint_of_the_route(four, four_files):
    # each route waypoint (a leg's start, and the end) is a waypoint of the files
    for w in FOUR:
        d = np.linalg.norm(four_files.position_ned - np.array(w.position_ned), axis=1)
        assert float(d.min()) < 1e-6
