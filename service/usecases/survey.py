"""The survey use-cases: a lawnmower survey from kinematic motions (or a physical
vehicle's trims and maneuvers), and the same with its turn-arounds refined.

:func:`run` serves a :class:`~service.schemas.survey.SurveyRequest` (``POST
/v1/missions/survey``, ``auvplan survey``); :func:`run_refined` is the refined
survey's job, and :func:`job_error` its judge.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from missions.areas import area_from_corner, area_from_geojson, area_from_kml, area_from_qgc_plan
from missions.geodesy import GeoOrigin
from missions.lanes import LaneOptions, LanePattern, plan_lanes
from missions.survey import Survey, SurveyArea, SurveyLeg, SurveyOptions, plan_survey
from models.actuators import ActuatorSet
from models.physical_actuators import PhysicalActuatorSet
from models.plant import Plant
from models.vehicle import ModelError
from planning.maneuvers.planner import PhysicalPlan
from planning.planner import Limits
from service.schemas.survey import (
    GeoPoint,
    SurveyLegOut,
    SurveyRefinementOut,
    SurveyRequest,
    SurveyResponse,
    TurnRefinementOut,
)
from service.usecases.convert import DomainError, constant_fields, to_plant, to_refine_options
from service.usecases.physical_plan import no_cruise_for_kinematic, physical_plan_options
from service.usecases.plan import pose_out, samples_out, segment_out, verification_out
from service.usecases.tracking_io import tracking_options, tracking_out
from tracking.verification import FRAGILE_M

JSON = dict[str, Any]

if TYPE_CHECKING:
    from missions.refined_survey import RefinedSurvey, TurnRefinement, TurnRefinementOptions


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
            elif a.kind == "qgc_plan":
                assert a.qgc_plan is not None
                area = area_from_qgc_plan(a.qgc_plan, given)
                angle = a.lane_angle_deg
            elif a.kind == "kml":
                assert a.kml is not None
                area = area_from_kml(a.kml, given)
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
                LaneOptions(
                    spacing_m=spacing,
                    angle_deg=angle,
                    turn_around_distance_m=a.turn_around_distance_m,
                    entry_corner=a.entry_corner,
                    depth_m=a.depth_m,
                    altitude_m=a.altitude_m,
                    seafloor_depth_m=a.seafloor_depth_m,
                    max_lanes=max_lanes,
                ),
            )
            origin = area.origin
    except ModelError as exc:
        raise exc.under("area") from exc
    legs = 2 * lanes.lane_count - 1
    if max_legs is not None and legs > max_legs:
        raise DomainError(
            "area", f"{legs} legs ({lanes.lane_count} lanes) exceed the limit of {max_legs}"
        )
    return lanes, origin


def build_survey(
    request: SurveyRequest, *, max_legs: int | None = None
) -> tuple[Survey, Plant, GeoOrigin | None]:
    """The planned survey of a request, its plant (vehicle, actuators, fluid and
    current) and its geodetic origin."""
    plant = to_plant(request)
    if isinstance(plant.actuators, PhysicalActuatorSet):
        return _physical_survey(request, plant, max_legs)
    constant_fields(plant.actuators, plant.vehicle)
    limits = kinematic_limits(request)
    lanes, origin = survey_lanes(request, max_legs=max_legs)
    survey = plan_survey(
        plant,
        lanes,
        limits,
        SurveyOptions(
            profile=request.profile,
            average_speed_mps=request.average_speed_mps,
            turn_segment_budget=request.turn_segment_budget,
            tracking=tracking_options(request.tracking),
        ),
    )
    return survey, plant, origin


def kinematic_limits(request: SurveyRequest) -> Limits:
    """The request's kinematic limits; :class:`DomainError` on ``cruise_rpm`` (physical
    actuators only) or a missing ``limits``."""
    no_cruise_for_kinematic(request.cruise_rpm, "survey")
    if request.limits is None:
        raise DomainError(
            "limits", "required for a kinematic survey: max_speed_mps and max_angular_rate_radps"
        )
    return Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps)


def _physical_survey(
    request: SurveyRequest, plant: Plant, max_legs: int | None
) -> tuple[Survey, Plant, GeoOrigin | None]:
    """A physical vehicle's survey: lanes on its cruise trim, turns of trims and
    maneuvers (:mod:`missions.physical_survey`)."""
    from missions.physical_survey import plan_physical_survey

    lanes, origin = survey_lanes(request, max_legs=max_legs)
    options = physical_plan_options(request)
    survey = plan_physical_survey(plant, lanes, options)
    return survey, plant, origin


def run(request: SurveyRequest, *, max_legs: int | None = None) -> SurveyResponse:
    """Serve a survey request; ``max_legs`` bounds transects plus turns.  With
    ``refine_turns`` every turn-around is refined too (:func:`run_refined`: what
    a survey job runs; the CLI runs it in-process)."""
    if request.refine_turns is not None:
        return run_refined(request, max_legs=max_legs)
    t0 = time.perf_counter()
    survey, plant, origin = build_survey(request, max_legs=max_legs)
    return survey_response(request, survey, plant.actuators, origin, None, t0)


def turn_options(request: SurveyRequest) -> TurnRefinementOptions:
    """The library's options for refining a survey's turns, from ``refine_turns``;
    :class:`DomainError` naming the field for a relation the schema cannot state."""
    from missions.refined_survey import TurnRefinementOptions
    from ocp.problem import Objective, ProblemError

    spec = request.refine_turns
    assert spec is not None
    if isinstance(to_plant(request).actuators, PhysicalActuatorSet):
        # a physical vehicle's survey flies at its cruise trim: no kinematic limits (its
        # turns are refined from trim to trim at the speed the dynamics give; the rate
        # is the library's default, for the duration guess of a turn without a plan,
        # which a physical survey's turns always have)
        max_speed: float | None = None
        max_rate = TurnRefinementOptions.max_angular_rate_radps
    else:
        limits = kinematic_limits(request)
        max_speed, max_rate = limits.max_speed_mps, limits.max_angular_rate_radps
    problem = spec.relation_problem()
    if problem is not None:
        raise DomainError(problem[0].replace("refine.", "refine_turns.", 1), problem[1])
    horizon: float | tuple[float, float] | None
    horizon = tuple(spec.horizon_s) if isinstance(spec.horizon_s, list) else spec.horizon_s  # type: ignore[assignment]
    if spec.objective == "time" and not isinstance(horizon, tuple) and horizon is not None:
        raise DomainError("refine_turns.horizon_s", "a time-optimal refinement needs [min, max]")
    try:
        return TurnRefinementOptions(
            refine=to_refine_options(spec, sample_dt_s=TURN_SAMPLE_DT_S, tracking=request.tracking),
            objective=Objective(spec.objective, time_weight=spec.time_weight),
            horizon_s=horizon,
            warm_start=spec.warm_start,
            max_speed_mps=max_speed,
            max_angular_rate_radps=max_rate,
            control_margin=spec.control_margin,
            keep_in=spec.keep_in,
        )
    except ProblemError as exc:
        raise exc.under("refine_turns") from exc
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        raise DomainError(f"refine_turns.{field}", reason or str(exc)) from exc


# Spacing of a refined turn's reference (s): a turn-around lasts tens of seconds, so a
# few hundred samples; the library coarsens it past 5000 samples on a long horizon.
TURN_SAMPLE_DT_S = 0.1


def run_refined(
    request: SurveyRequest, *, max_legs: int | None = None, progress: Any = None
) -> SurveyResponse:
    """The survey with every turn-around refined by the OCP, tracked and flown
    (:func:`missions.refined_survey.refine_survey_turns`); ``progress(done, total)``
    is told after each turn."""
    from missions.refined_survey import refine_survey_turns

    t0 = time.perf_counter()
    options = turn_options(request)
    survey, plant, origin = build_survey(request, max_legs=max_legs)
    refined = refine_survey_turns(survey, plant, options, on_progress=progress)
    return survey_response(request, survey, plant.actuators, origin, refined, t0)


def _physical_leg_out(
    leg: SurveyLeg, plan: PhysicalPlan, actuators: ActuatorSet, gains: bool, t_start_s: float
) -> SurveyLegOut:
    """A physical vehicle's leg: its trims and maneuvers, feedforward and gains in the
    actuators' API units (rpm, degrees)."""
    from service.usecases.physical_plan import physical_plan_response

    assert isinstance(actuators, PhysicalActuatorSet)
    out = physical_plan_response(plan, actuators, 0.0, include_gains=gains)
    per_internal = np.asarray(actuators.api_per_internal, dtype=float)
    controller = None if plan.tracking is None else plan.tracking.in_units(per_internal)
    return _leg(
        leg,
        t_start_s,
        segments=out.segments,
        verification=verification_out(
            None, plan.tracking_verification, controller, positions=gains
        ),
        samples=out.samples if gains else None,
        tracking=out.tracking if gains else None,
    )


def _leg(leg: SurveyLeg, t_start_s: float, **parts: Any) -> SurveyLegOut:
    """The parts every leg has, from its plan, and ``parts`` (segments, verification,
    samples, tracking) as the plan's kind gives them."""
    p = leg.plan
    return SurveyLegOut(
        index=leg.index,
        kind=leg.kind,
        status=p.status,
        reason=p.reason,
        needs_refinement=leg.needs_refinement,
        note=leg.note,
        t_start_s=t_start_s,
        duration_s=p.total_duration_s,
        start=pose_out(p.start_pose),
        goal=pose_out(p.goal_pose),
        refinement=None,
        **parts,
    )


def _leg_out(
    leg: SurveyLeg, gains: bool, t_start_s: float, actuators: ActuatorSet | None = None
) -> SurveyLegOut:
    p = leg.plan
    if isinstance(p, PhysicalPlan):
        assert actuators is not None
        return _physical_leg_out(leg, p, actuators, gains, t_start_s)
    return _leg(
        leg,
        t_start_s,
        segments=[segment_out(s) for s in p.segments],
        verification=verification_out(
            p.verification, p.tracking_verification, p.tracking, positions=gains
        ),
        samples=samples_out(p.samples) if gains else None,
        tracking=tracking_out(p.tracking, True) if gains else None,
    )


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _turn_refinement_out(turn: TurnRefinement) -> TurnRefinementOut:
    r = turn.result
    return TurnRefinementOut(
        status=turn.status,
        reason=turn.reason,
        solver_status=None if r is None else r.solver_status,
        objective=None if r is None else _finite(r.objective),
        iterations=None if r is None else r.iterations,
        horizon_s=None if r is None else r.horizon_s,
        solve_time_s=None
        if r is None
        else (0.0 if turn.solved_for is not None else r.solve_time_s),
        solved_for=turn.solved_for,
        max_violation=None if r is None else _finite(r.max_violation),
        notes=[] if r is None else list(r.notes),
    )


def _refined_leg_out(
    leg: SurveyLeg, turn: TurnRefinement, gains: bool, t_start_s: float, actuators: ActuatorSet
) -> SurveyLegOut:
    """A turn-around leg of a refined survey: the refined turn where it was refined, the
    kinematic leg with the refinement's reason where not.  A physical set's refined
    turn in its API units (rpm, degrees: the feedforward and the gains alike)."""
    out = _leg_out(leg, gains, t_start_s, actuators)
    refinement = _turn_refinement_out(turn)
    r = turn.result
    if not turn.refined or r is None:
        what = "was not used" if turn.status == "kept" else "failed"
        return out.model_copy(
            update={
                "note": f"{leg.note}; the OCP refinement {what}: {turn.reason}",
                "refinement": refinement,
            }
        )
    v = r.verification if r.verification is not None and r.verification.success else None
    dense, controller, units = r.dense, r.tracking, None
    if isinstance(actuators, PhysicalActuatorSet):
        scale = np.asarray(actuators.api_per_internal, dtype=float)
        dense = dataclasses.replace(dense, controls=dense.controls * scale)
        controller = None if controller is None else controller.in_units(scale)
        units = list(actuators.api_units)
    return out.model_copy(
        update={
            "status": "refined",
            "reason": turn.reason,
            "needs_refinement": False,
            "note": "refined by the OCP, flown in closed loop with its own gains"
            + ("" if turn.solved_for is None else f" (the refinement of leg {turn.solved_for})"),
            "duration_s": float(r.horizon_s),
            "segments": [],
            "verification": verification_out(
                v, r.tracking_verification, controller, positions=False
            ),
            "samples": samples_out(dense),
            "tracking": tracking_out(controller, gains, units),
            "refinement": refinement,
        }
    )


def _only_nominal(leg: SurveyLegOut) -> bool:
    """A leg the mission flies (planned or refined) whose disturbed cases do not all
    hold."""
    closed = None if leg.verification is None else leg.verification.closed_loop
    return leg.status in ("planned", "refined") and closed is not None and closed.robust is False


def survey_response(
    request: SurveyRequest,
    survey: Survey,
    actuators: ActuatorSet,
    origin: GeoOrigin | None,
    refined: RefinedSurvey | None,
    t0: float,
) -> SurveyResponse:
    """The JSON answer of a survey, refined (``refined``) or not."""
    area = survey.area
    gains = request.tracking.include_gains
    out = []
    for leg in survey.legs:
        turn = None if refined is None else refined.turn(leg.index)
        if refined is None:
            out.append(_leg_out(leg, gains, leg.t_start_s, actuators))
        elif turn is None:
            out.append(_leg_out(leg, gains, refined.t_start_s[leg.index], actuators))
        else:
            out.append(_refined_leg_out(leg, turn, gains, refined.t_start_s[leg.index], actuators))
    pattern = area if isinstance(area, LanePattern) else None
    needs = list(survey.needs_refinement) if refined is None else list(refined.not_flown)
    notes = list(survey.notes)
    fragile = [leg.index for leg in out if _only_nominal(leg)]
    if fragile:
        notes.append(
            f"{len(fragile)} leg(s) flown only nominally (a disturbed case fails or ends more "
            f"than {FRAGILE_M:g} m off; each leg's reason names them): "
            + ", ".join(map(str, fragile))
        )
    summary = None
    if refined is not None:
        summary = SurveyRefinementOut(
            status=refined.status,
            turns=len(refined.turns),
            solves=refined.solves,
            refined_legs=[t.leg_index for t in refined.turns if t.refined],
            kept_legs=[t.leg_index for t in refined.turns if t.status == "kept"],
            failed_legs=[t.leg_index for t in refined.turns if t.status == "failed"],
            elapsed_s=refined.elapsed_s,
        )
        kept = (
            f", {len(summary.kept_legs)} kinematic turn(s) kept over refinements that are not "
            "robust"
            if summary.kept_legs
            else ""
        )
        notes.append(
            f"turn-arounds refined by the OCP: {refined.status} ({len(summary.refined_legs)} of "
            f"{len(refined.turns)} in {refined.solves} distinct solves{kept}); the mission "
            "duration counts the refined turns' durations"
        )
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
        total_duration_s=survey.total_duration_s if refined is None else refined.total_duration_s,
        needs_refinement=needs,
        exact=not needs,
        not_robust=fragile,
        notes=notes,
        refinement=summary,
        elapsed_s=time.perf_counter() - t0,
    )


def job_error(result: JSON) -> JSON | None:
    """A refined survey none of whose turn-arounds was refined or kept (a robust
    kinematic turn over a refinement that is not) fails its job, keeping the result
    (each turn's reason is in its leg); one with some refined or kept succeeds, its
    ``refinement.status`` (``partial``), ``kept_legs`` and ``failed_legs`` saying which
    were not refined."""
    refinement = result.get("refinement") or {}
    if refinement.get("status") != "failed":
        return None
    reasons = [
        f"leg {leg['index']}: {leg['refinement']['reason']}"
        for leg in result.get("legs", [])
        if leg.get("refinement") and leg["refinement"].get("status") == "failed"
    ]
    return {
        "type": "/problems/survey-refinement-failed",
        "detail": "no turn-around of the survey was refined ("
        + "; ".join(reasons[:3])
        + ("; ..." if len(reasons) > 3 else "")
        + ")",
        "field": "body.refine_turns",
    }
