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

from missions.survey import SurveyArea, plan_survey
from models.vehicle import ModelError
from planning.planner import Limits
from service.adapter import DomainError, to_actuators, to_vehicle
from service.commands.jsonio import add_input_argument, run_json_command
from service.commands.plan import pose_out, samples_out, segment_out, verification_out
from service.schemas.survey import SurveyLegOut, SurveyRequest, SurveyResponse
from service.tracking_io import tracking_options, tracking_out


def run_survey(request: SurveyRequest, *, max_legs: int | None = None) -> SurveyResponse:
    """Serve a survey request; ``max_legs`` bounds transects plus turns."""
    t0 = time.perf_counter()
    vehicle = to_vehicle(request.vehicle)
    actuators = to_actuators(request.actuators, vehicle)
    a = request.area
    try:
        area = SurveyArea(
            origin_ned=(a.origin_ned[0], a.origin_ned[1], a.origin_ned[2]),
            heading_rad=math.radians(a.heading_deg),
            length_m=a.length_m,
            width_m=a.width_m,
            lane_spacing_m=a.lane_spacing_m,
            swath_width_m=a.swath_width_m,
            overlap=a.overlap,
            side=a.side,
        )
        legs = 2 * area.lane_count - 1
        if max_legs is not None and legs > max_legs:
            raise DomainError(
                "area", f"{legs} legs ({area.lane_count} lanes) exceed the limit of {max_legs}"
            )
        survey = plan_survey(
            vehicle,
            actuators,
            request.fluid,
            area,
            Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps),
            profile=request.profile,
            average_speed_mps=request.average_speed_mps,
            turn_segment_budget=request.turn_segment_budget,
            current_ned=np.asarray(request.current_ned_mps, dtype=float),
            tracking=tracking_options(request.tracking),
        )
    except ModelError as exc:
        raise DomainError(exc.field, exc.reason) from exc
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
                verification=verification_out(v, p.tracking_verification, p.tracking),
                samples=samples_out(p.samples) if gains else None,
                tracking=tracking_out(p.tracking, True) if gains else None,
            )
        )
    return SurveyResponse(
        fluid=request.fluid,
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
