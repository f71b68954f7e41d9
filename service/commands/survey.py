"""``auvplan survey``: a lawnmower survey from kinematic motions.

:func:`run_survey` serves a :class:`~service.schemas.survey.SurveyRequest` (the HTTP
router calls it too).
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np

from missions.areas import area_from_corner, area_from_geojson
from missions.geodesy import GeoOrigin
from missions.lanes import LanePattern, plan_lanes
from missions.survey import Survey, SurveyArea, plan_survey
from models.actuators import ActuatorSet
from models.vehicle import ModelError
from planning.planner import Limits
from service.adapter import DomainError, constant_fields, to_actuators, to_vehicle
from service.commands.jsonio import add_input_argument, run_json_command
from service.commands.plan import pose_out, samples_out, segment_out, verification_out
from service.schemas.survey import GeoPoint, SurveyLegOut, SurveyRequest, SurveyResponse
from service.tracking_io import tracking_options, tracking_out


def survey_lanes(
    request: SurveyRequest, *, max_legs: int | None = None
) -> tuple[SurveyArea | LanePattern, GeoOrigin | None]:
    """The lanes of a survey request and the geodetic origin of their NED frame (none
    for a local rectangle); ``max_legs`` bounds transects plus connections."""
    a = request.area
    max_lanes = None if max_legs is None else (max_legs + 1) // 2
    spacing = a.lane_spacing_m
    if spacing is None:
        assert a.swath_width_m is not None
        spacing = a.swath_width_m * (1.0 - (a.overlap or 0.0))
    try:
        if a.kind == "local":
            assert a.origin_ned is not None and a.length_m is not None and a.width_m is not None
            local = SurveyArea(
                origin_ned=(a.origin_ned[0], a.origin_ned[1], a.origin_ned[2]),
                heading_rad=math.radians(a.heading_deg),
                length_m=a.length_m,
                width_m=a.width_m,
                lane_spacing_m=a.lane_spacing_m,
                swath_width_m=a.swath_width_m,
                overlap=a.overlap,
                side=a.side,
            )
            lanes: SurveyArea | LanePattern = local
            origin = None
        else:
            given = None
            if a.origin is not None:
                given = GeoOrigin(
                    a.origin.latitude_deg, a.origin.longitude_deg, field="area.origin"
                )
            if a.kind == "geojson":
                assert a.geojson is not None
                area = area_from_geojson(a.geojson, given)
                angle = a.lane_angle_deg
            else:
                assert a.corner is not None and a.bearing_deg is not None
                assert a.length_m is not None and a.width_m is not None
                area = area_from_corner(
                    a.corner.latitude_deg,
                    a.corner.longitude_deg,
                    a.bearing_deg,
                    a.length_m,
                    a.width_m,
                    a.side,
                )
                if given is not None:
                    raise DomainError("area.origin", "a corner area's origin is its corner")
                angle = a.bearing_deg if a.lane_angle_deg is None else a.lane_angle_deg
            lanes = plan_lanes(
                area,
                spacing_m=spacing,
                angle_deg=angle,
                turn_around_distance_m=a.turn_around_distance_m,
                entry_corner=a.entry_corner,
                depth_m=a.depth_m,
                altitude_m=a.altitude_m,
                seafloor_depth_m=a.seafloor_depth_m,
                max_lanes=max_lanes,
            )
            origin = area.origin
    except ModelError as exc:
        field = exc.field if exc.field.startswith("area") else f"area.{exc.field}"
        raise DomainError(field, exc.reason) from exc
    legs = 2 * lanes.lane_count - 1
    if max_legs is not None and legs > max_legs:
        raise DomainError(
            "area", f"{legs} legs ({lanes.lane_count} lanes) exceed the limit of {max_legs}"
        )
    return lanes, origin


def build_survey(
    request: SurveyRequest, *, max_legs: int | None = None
) -> tuple[Survey, ActuatorSet, GeoOrigin | None]:
    """The planned survey of a request, its actuators and its geodetic origin."""
    vehicle = to_vehicle(request.vehicle)
    actuators = constant_fields(to_actuators(request.actuators, vehicle), vehicle)
    lanes, origin = survey_lanes(request, max_legs=max_legs)
    try:
        survey = plan_survey(
            vehicle,
            actuators,
            request.fluid,
            lanes,
            Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps),
            profile=request.profile,
            average_speed_mps=request.average_speed_mps,
            turn_segment_budget=request.turn_segment_budget,
            current_ned=np.asarray(request.current_ned_mps, dtype=float),
            tracking=tracking_options(request.tracking),
        )
    except ModelError as exc:
        raise DomainError(exc.field, exc.reason) from exc
    return survey, actuators, origin


def run_survey(request: SurveyRequest, *, max_legs: int | None = None) -> SurveyResponse:
    """Serve a survey request; ``max_legs`` bounds transects plus turns."""
    t0 = time.perf_counter()
    survey, actuators, origin = build_survey(request, max_legs=max_legs)
    area = survey.area
    out = []
    gains = request.tracking.include_gains
    for leg in survey.legs:
        p = leg.plan
        v = p.verification
        out.append(
            SurveyLegOut(
                index=leg.index,
                kind=leg.kind,
                status=p.status,
                reason=p.reason,
                needs_refinement=leg.needs_refinement,
                note=leg.note,
                t_start_s=leg.t_start_s,
                duration_s=p.total_duration_s,
                start=pose_out(p.start_pose),
                goal=pose_out(p.goal_pose),
                segments=[segment_out(s) for s in p.segments],
                verification=verification_out(
                    v, p.tracking_verification, p.tracking, positions=gains
                ),
                samples=samples_out(p.samples) if gains else None,
                tracking=tracking_out(p.tracking, True) if gains else None,
            )
        )
    pattern = area if isinstance(area, LanePattern) else None
    return SurveyResponse(
        fluid=request.fluid,
        origin=None
        if origin is None
        else GeoPoint(latitude_deg=origin.latitude_deg, longitude_deg=origin.longitude_deg),
        lane_angle_deg=None if pattern is None else pattern.angle_deg,
        cells=None if pattern is None else pattern.cells,
        input_names=list(actuators.names),
        lane_count=area.lane_count,
        lane_spacing_m=area.lane_offset_m,
        legs=out,
        total_duration_s=survey.total_duration_s,
        needs_refinement=list(survey.needs_refinement),
        exact=survey.exact,
        notes=list(survey.notes),
        elapsed_s=time.perf_counter() - t0,
    )


def _handle(args: argparse.Namespace) -> int:
    return run_json_command(args, SurveyRequest, run_survey)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "survey", help="lawnmower survey: transects and turn-arounds from kinematic motions"
    )
    add_input_argument(parser)
    parser.set_defaults(handler=_handle)
