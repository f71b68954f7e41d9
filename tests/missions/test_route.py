"""Waypoint routes from timed trajectories, and surveys of polygon areas end to end."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from missions.areas import area_from_corner, area_from_geojson
from missions.exports.moos_bhv import waypoint_behaviour
from missions.exports.table import TrajectoryTable
from missions.geodesy import GeoOrigin
from missions.lanes import LaneOptions, plan_lanes
from missions.route import (
    CAPTURE_RADIUS_M,
    _segment_distances,
    route_from_survey,
    route_from_table,
)
from missions.survey import plan_survey
from models.actuators import coordinate_inputs
from models.plant import Plant
from models.vehicle import ModelError, remus100_paper
from planning.planner import Limits
from tests.missions.test_lanes import ORIGIN, bay_and_island

ORIGIN_2 = GeoOrigin(59.9, 10.7)


def circle_table(radius: float = 50.0, n: int = 2001) -> TrajectoryTable:
    """A half circle then a straight line, heading along the path, 1 m/s."""
    s = np.linspace(0.0, math.pi * radius + 200.0, n)
    arc = np.minimum(s, math.pi * radius)
    line = np.maximum(s - math.pi * radius, 0.0)
    north = radius * np.sin(arc / radius) - line
    east = radius * (1 - np.cos(arc / radius))
    yaw = np.where(s < math.pi * radius, arc / radius, math.pi)
    q = np.column_stack([np.cos(yaw / 2), 0 * s, 0 * s, np.sin(yaw / 2)])
    position = np.column_stack([north, east, np.full(n, 12.0)])
    return TrajectoryTable.from_lists(s, position, q, None, None, [], breaks_s=())


def test_waypoints_at_the_spacing_and_the_deviation_they_report() -> None:
    table = circle_table()
    route = route_from_table(table, ORIGIN_2, spacing_m=10.0)
    arc = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(table.position, axis=0), axis=1))]
    )
    idx = [int(np.argmin(np.abs(table.t_s - t))) for t in route.t_s]
    gaps = np.diff(arc[idx])
    # along the curve waypoints are 10 m apart (to the sample step, 0.18 m); the
    # straight 200 m run keeps only its ends
    assert np.all(gaps[:-1] <= 10.0 + 0.2)
    assert gaps[-1] == pytest.approx(200.0, abs=10.2)
    # the chord of a 10 m arc on a 50 m radius sags r (1 - cos(s / 2r)) = 0.25 m
    assert route.max_deviation_m == pytest.approx(50.0 * (1 - math.cos(0.1)), rel=0.05)
    # an independent check of the deviation over every sample
    worst = max(
        float(
            np.max(
                _segment_distances(table.position[a : b + 1], table.position[a], table.position[b])
            )
        )
        for a, b in zip(idx[:-1], idx[1:], strict=True)
    )
    assert worst == pytest.approx(route.max_deviation_m)
    assert route.off_axis_s == 0.0  # the bow points along the path throughout
    assert np.allclose(route.speed_mps[1:], 1.0, rtol=0.01)  # chord / time, 1 m/s on the arc
    assert any("0.25" in note for note in route.notes)


def test_finer_spacing_follows_the_path_closer() -> None:
    table = circle_table()
    coarse = route_from_table(table, ORIGIN_2, spacing_m=20.0)
    fine = route_from_table(table, ORIGIN_2, spacing_m=2.0)
    assert len(fine.t_s) > 5 * len(coarse.t_s)
    assert fine.max_deviation_m < coarse.max_deviation_m / 50  # sag ~ s^2: 100x


def test_sideways_motion_is_reported_as_lost_to_a_waypoint_follower() -> None:
    t = np.linspace(0.0, 20.0, 201)
    position = np.column_stack([0 * t, t, np.full_like(t, 5.0)])  # east, bow north: sway
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    table = TrajectoryTable.from_lists(t, position, q, None, None, [])
    route = route_from_table(table, ORIGIN_2, spacing_m=5.0)
    assert route.off_axis_s == pytest.approx(20.0, abs=0.2)
    assert any("bow does not point" in note for note in route.notes)


def test_bad_spacing_names_the_field() -> None:
    with pytest.raises(ModelError) as err:
        route_from_table(circle_table(), ORIGIN_2, spacing_m=0.0)
    assert err.value.field == "waypoint_spacing_m"


def test_polygon_survey_legs_follow_the_lanes_and_reuse_congruent_plans() -> None:
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, range(1, 7))
    area = area_from_geojson(bay_and_island(), ORIGIN)
    lanes = plan_lanes(
        area, LaneOptions(spacing_m=40.0, angle_deg=0.0, depth_m=20.0, turn_around_distance_m=10.0)
    )
    survey = plan_survey(Plant(vehicle, actuators, "viscous"), lanes, Limits(1.5, 0.3))
    # (turns of 40 m are exact but open-loop unstable: they are flagged for the OCP)
    assert len(survey.legs) == 2 * lanes.lane_count - 1
    for lane, leg in zip(lanes.lanes, survey.legs[::2], strict=True):
        assert leg.kind == "transect"
        start, end = leg.plan.start_pose[:3, 3], leg.plan.goal_pose[:3, 3]
        d = np.subtract(lane.end, lane.start) / lane.length_m
        # on the lane's line, from its run-out's start to its run-out's end, less what a
        # turn-around begun early (to keep within the buffered area) takes of the run-out
        for p, q, sign in ((start, lane.start, -1.0), (end, lane.end, 1.0)):
            along = float((p[:2] - np.array(q)) @ d) * sign
            assert np.linalg.norm(p[:2] - np.array(q) - sign * along * d) < 1e-6
            assert -1e-6 <= along <= 10.0 + 1e-6
        assert start[2] == end[2] == 20.0
    region = area.polygon.buffer(10.0)
    note = next((n for n in survey.notes if "leave the area buffered" in n), "[]")
    named = {int(k) for k in re.findall(r"\d+", note[note.index("[") : note.index("]")])}
    for k, leg in enumerate(survey.legs[1::2]):
        position = leg.plan.samples.position[:, :2]
        out = float(np.max(shapely.distance(region, shapely.points(position))))
        assert out <= 0.05 or k in named, (k, out)  # a turn leaving the buffer is named
    route = route_from_survey(survey, area.origin, spacing_m=10.0)
    # every lane end is a waypoint (legs start and end at waypoints)
    for leg in survey.legs:
        p = leg.plan.goal_pose[:3, 3]
        assert np.min(np.linalg.norm(route.position_ned - p, axis=1)) < 1e-6


def test_2_km_survey_of_199_legs_plans_a_handful() -> None:
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, range(1, 7))
    area = area_from_corner(41.5, -70.7, 0.0, 2000.0, 2000.0)
    lanes = plan_lanes(area, LaneOptions(spacing_m=20.0, angle_deg=0.0, depth_m=10.0))
    survey = plan_survey(Plant(vehicle, actuators, "viscous"), lanes, Limits(1.5, 0.3))
    assert len(survey.legs) == 199
    # congruent legs planned once: one transect, one turn each way
    distinct = {round(leg.plan.total_duration_s, 9) for leg in survey.legs}
    assert len(distinct) <= 3


@pytest.mark.slow
def test_thousands_of_legs_within_the_response_bound() -> None:
    from service.schemas.survey import SurveyRequest
    from service.settings import Settings
    from service.usecases.survey import run as run_survey

    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "area": {
            "corner": {"latitude_deg": 41.5, "longitude_deg": -70.7},
            "bearing_deg": 0.0,
            "length_m": 2000.0,
            "width_m": 2000.0,
            "lane_spacing_m": 2.0,
            "depth_m": 10.0,
        },
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
        "average_speed_mps": 1.6,
    }
    limit = Settings().max_survey_legs
    answer = run_survey(SurveyRequest.model_validate(body), max_legs=limit)
    assert len(answer.legs) == 1999 <= limit and answer.exact
    # congruent legs are planned once: one transect and two mirror-image turns
    assert len({round(leg.duration_s, 9) for leg in answer.legs}) <= 3
    per_leg = len(answer.model_dump_json()) / len(answer.legs)
    # measured 5498 bytes with each leg's closed-loop figures, its uncertainty box's five
    # cases and its margin (issue 33; 3071 before the box, 1648 before the closed loop,
    # issue 11): the leg limit bounds a response near 12 MB
    assert per_leg < 6000


def clustered_connection() -> TrajectoryTable:
    """A 100 m run north, a connection of six short segments (1.2 m each, a zig-zag in a
    3 m box: the shape of a sway-and-yaw connection between two cells), and a 100 m
    run east; a break at every segment start, as a plan or survey gives."""
    pieces = [np.column_stack([np.linspace(0, 100, 201), np.zeros(201)])]
    corner = [(100.0, 0.0), (101.2, 0.0), (101.2, 1.2), (102.4, 1.2), (102.4, 2.4),
              (103.0, 3.0)]  # fmt: skip
    for a, b in zip(corner[:-1], corner[1:], strict=True):
        pieces.append(
            np.column_stack([np.linspace(a[0], b[0], 13), np.linspace(a[1], b[1], 13)])[1:]
        )
    pieces.append(np.column_stack([np.full(201, 103.0), np.linspace(3, 103, 201)])[1:])
    breaks_at = np.cumsum([len(p) for p in pieces])[:-1]
    xy = np.concatenate(pieces)
    t = np.arange(len(xy), dtype=float)
    position = np.column_stack([xy, np.full(len(xy), 10.0)])
    return TrajectoryTable.from_lists(
        t, position, None, None, None, [], breaks_s=tuple(float(t[k]) for k in breaks_at)
    )


def test_waypoints_within_the_capture_radius_are_merged() -> None:
    table = clustered_connection()
    route = route_from_table(table, GeoOrigin(41.5, -70.7), spacing_m=10.0)
    step = np.linalg.norm(np.diff(route.position_ned, axis=0), axis=1)
    # a follower reaches every waypoint in turn: none within the capture radius (3 m,
    # the MOOS capture_radius written) of the one before (before: six, 1.2 m apart)
    assert float(step.min()) >= CAPTURE_RADIUS_M
    assert np.allclose(route.position_ned[0], table.position[0])
    assert np.allclose(route.position_ned[-1], table.position[-1])
    assert any("merged" in note for note in route.notes)
    # the deviation it reports is the real one: every sample against the polyline
    line = LineString(route.position_ned[:, :2])
    worst = max(line.distance(Point(p)) for p in table.position[:, :2])
    assert worst <= route.max_deviation_m + 1e-9
    assert worst < 3.0  # the corner is cut by less than the capture radius
    moos = waypoint_behaviour(route)
    assert f"capture_radius = {CAPTURE_RADIUS_M:g}" in moos


def test_a_route_that_ends_where_it_starts_keeps_both_ends() -> None:
    t = np.linspace(0.0, 10.0, 11)
    position = np.column_stack([np.sin(t / 10 * math.pi), np.zeros(11), np.full(11, 5.0)])
    route = route_from_table(
        TrajectoryTable.from_lists(t, position, None, None, None, []), GeoOrigin(41.5, -70.7)
    )
    assert len(route.t_s) == 2
    assert route.t_s[0] == 0.0 and route.t_s[-1] == 10.0
