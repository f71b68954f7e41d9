"""``POST /v1/plans`` for physical actuators (a propeller and fins): the plan of trims and
maneuvers of :mod:`planning.maneuvers`, as the plan schema gives it, with the
commands, the feedforward and the feedback in the API's units (rpm, degrees)."""

from __future__ import annotations

import math
import time

import numpy as np

from models.physical_actuators import PhysicalActuatorSet
from models.plant import Plant
from models.trajectory import Trajectory
from planning.maneuvers.library import LibraryOptions
from planning.maneuvers.planner import (
    TRIM_SAMPLE_S,
    PhysicalPlan,
    PhysicalPlanOptions,
    PlanPiece,
    plan_physical,
)
from service.schemas.plans import PhysicalSegmentOut, PlanRequest, PlanResponse
from service.schemas.survey import SurveyRequest
from service.usecases.convert import DomainError, to_pose
from service.usecases.plan import samples_out, verification_out
from service.usecases.tracking_io import tracking_options, tracking_out

DEFAULT_CRUISE_RPM = 1250.0


def _segment_out(piece: PlanPiece, per_internal: np.ndarray) -> PhysicalSegmentOut:
    trim = piece.kind == "trim"
    return PhysicalSegmentOut(
        kind="trim" if trim else "maneuver",
        name=piece.name,
        t_start_s=piece.t_start_s,
        t_end_s=piece.t_end_s,
        duration_s=piece.t_end_s - piece.t_start_s,
        start_position=[float(v) for v in piece.start.position],
        start_heading_deg=math.degrees(piece.start.heading_rad),
        turn_rate_deg_s=math.degrees(piece.turn_rate_rad_s) if trim else None,
        depth_rate_mps=piece.depth_rate_mps if trim else None,
        radius_m=piece.radius_m if trim and math.isfinite(piece.radius_m) else None,
        commands=[float(c) for c in piece.commands * per_internal],
    )


def _thinned(reference: Trajectory, max_samples: int) -> slice:
    """Every k-th sample, so that at most ``max_samples`` go out (the design and the
    flights use them all)."""
    step = max(1, math.ceil(len(reference.t_s) / max(1, max_samples)))
    return slice(None, None, step)


def physical_plan_response(
    plan: PhysicalPlan,
    actuators: PhysicalActuatorSet,
    elapsed_s: float,
    *,
    include_gains: bool = True,
    max_samples: int = 5000,
) -> PlanResponse:
    """The plan schema's answer for a :class:`PhysicalPlan`: commands, feedforward and
    gains in the actuators' API units (``input_units``), as refinements give them."""
    per_internal = np.asarray(actuators.api_per_internal, dtype=float)
    controller = None if plan.tracking is None else plan.tracking.in_units(per_internal)
    reference = plan.samples
    in_units = Trajectory(
        reference.t_s,
        reference.position,
        reference.quaternion,
        reference.velocity,
        reference.controls * per_internal,
    )
    keep = _thinned(in_units, max_samples)
    return PlanResponse(
        status=plan.status,
        reason=plan.reason,
        input_names=list(actuators.names),
        input_fields=[],
        input_units=list(actuators.api_units),
        segments=[_segment_out(p, per_internal) for p in plan.pieces],
        word=plan.word or None,
        samples=samples_out(in_units, keep),
        tracking=tracking_out(controller, include_gains, list(actuators.api_units)),
        verification=verification_out(None, plan.tracking_verification, controller),
        total_duration_s=plan.total_duration_s,
        sample_dt_s=TRIM_SAMPLE_S * (keep.step or 1),
        composition_error_m=plan.composition_error[0],
        composition_error_rad=plan.composition_error[1],
        closest=None,
        elapsed_s=elapsed_s,
    )


def no_cruise_for_kinematic(cruise_rpm: float | None, what: str) -> None:
    """:class:`DomainError` on ``cruise_rpm`` given for a kinematic ``what`` (plan,
    survey)."""
    if cruise_rpm is not None:
        raise DomainError(
            "cruise_rpm",
            f"only for physical actuators (a propeller and fins): kinematic "
            f"{what}s are rest to rest, time-scaled within limits",
        )


def physical_plan_options(request: PlanRequest | SurveyRequest) -> PhysicalPlanOptions:
    """The planner's options (cruise, margin, tracking) of a physical plan or survey
    request."""
    rpm = DEFAULT_CRUISE_RPM if request.cruise_rpm is None else request.cruise_rpm
    options = PhysicalPlanOptions(
        library=LibraryOptions(cruise_rpm=rpm, control_margin=request.control_margin),
        tracking=tracking_options(request.tracking),
    )
    return options


def run_physical_plan(request: PlanRequest, plant: Plant, *, max_samples: int) -> PlanResponse:
    """Serve a plan request for physical actuators; :class:`DomainError` names the field
    where no plan can be made (no trim at the cruise rpm, no turn within the margin)."""
    t0 = time.perf_counter()
    start = to_pose(request.start, "start")
    goal = to_pose(request.goal, "goal")
    options = physical_plan_options(request)
    actuators = plant.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    plan = plan_physical(plant, start, goal, options)
    return physical_plan_response(
        plan,
        actuators,
        time.perf_counter() - t0,
        include_gains=request.tracking.include_gains,
        max_samples=max_samples,
    )


__all__ = ["DEFAULT_CRUISE_RPM", "physical_plan_response", "run_physical_plan"]
