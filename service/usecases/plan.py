"""The plan use-case (``POST /v1/plans``, ``auvplan plan``): a kinematic motion plan
between two configurations.

:func:`run` serves a :class:`~service.schemas.plans.PlanRequest` (physical actuators:
:mod:`service.usecases.physical_plan`); :func:`plan_response` turns a
:class:`planning.planner.Plan` into its JSON schema.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from models.physical_actuators import PhysicalActuatorSet
from models.se3 import rotation_to_euler_zyx, rotation_to_quaternion
from models.trajectory import Trajectory, Verification
from planning.planner import Limits, Plan, PlanSegment, plan_motion
from service.schemas.plans import (
    PlanRequest,
    PlanResponse,
    PoseOut,
    SamplesOut,
    SegmentOut,
    VerificationOut,
)
from service.schemas.tracking import finite_or_none
from service.usecases.convert import DomainError, constant_fields, rows, to_plant, to_pose
from service.usecases.tracking_io import closed_loop_out, tracking_options, tracking_out
from tracking import TrackingController, TrackingVerification

DEFAULT_MAX_SAMPLES = 5000


def pose_out(g: NDArray[np.float64]) -> PoseOut:
    """A 4x4 configuration as position, quaternion and ZYX Euler angles (degrees)."""
    return PoseOut(
        position=[float(v) for v in g[:3, 3]],
        quaternion=[float(v) for v in rotation_to_quaternion(g[:3, :3])],
        euler_deg=[float(v) for v in np.degrees(rotation_to_euler_zyx(g[:3, :3]))],
    )


def segment_out(s: PlanSegment) -> SegmentOut:
    return SegmentOut(
        field=[float(v) for v in s.field],
        extent=s.extent,
        duration_s=s.duration_s,
        t_start_s=s.t_start_s,
        profile=s.profile,
        coefficients=rows(s.coefficients),
        family_index=s.family_index,
        family_kind=s.family_kind,  # type: ignore[arg-type]
        binding_limit=s.binding_limit,
        decoupling_residual=s.decoupling_residual,
        description=s.description,
        unusual=s.unusual,
    )


def verification_out(
    v: Verification | None,
    tracked: TrackingVerification | None = None,
    controller: TrackingController | None = None,
    *,
    positions: bool = True,
) -> VerificationOut | None:
    """The open-loop replay and the closed-loop cases of a plan, a survey leg or a
    refinement, as the schema gives them (``positions``: with the nominal flight's)."""
    if v is None and tracked is None:
        return None
    return VerificationOut(
        final_position_error_m=None if v is None else finite_or_none(v.final_position_error_m),
        final_attitude_error_rad=None if v is None else finite_or_none(v.final_attitude_error_rad),
        max_deviation_m=None if v is None else finite_or_none(v.max_deviation_m),
        final_speed_mps=None if v is None else finite_or_none(v.final_speed_mps),
        closed_loop=closed_loop_out(tracked, controller, positions),
    )


def samples_out(traj: Trajectory, keep: slice = slice(None)) -> SamplesOut:
    """A sampled trajectory (``keep``: which rows) as the schema gives it."""
    return SamplesOut(
        t_s=np.asarray(traj.t_s[keep], dtype=float).tolist(),
        position=rows(traj.position[keep]) if len(traj.t_s[keep]) else [],
        quaternion=rows(traj.quaternion[keep]) if len(traj.t_s[keep]) else [],
        velocity=rows(traj.velocity[keep]) if len(traj.t_s[keep]) else [],
        controls=rows(traj.controls[keep]) if len(traj.t_s[keep]) else [],
    )


def plan_response(
    plan: Plan, elapsed_s: float, *, samples: bool = True, include_gains: bool = True
) -> PlanResponse:
    """The JSON answer of a plan (``samples=False`` leaves the sample lists empty,
    ``include_gains=False`` the gains)."""
    v = plan.verification
    traj = plan.samples
    keep = slice(None) if samples else slice(0, 0)
    return PlanResponse(
        status=plan.status,
        reason=plan.reason,
        input_names=list(plan.input_names),
        input_fields=rows(plan.input_fields.T),
        segments=[segment_out(s) for s in plan.segments],
        samples=samples_out(traj, keep),
        tracking=tracking_out(plan.tracking, include_gains and samples),
        verification=verification_out(v, plan.tracking_verification, plan.tracking),
        total_duration_s=plan.total_duration_s,
        sample_dt_s=plan.sample_dt_s,
        composition_error_m=plan.composition_error[0],
        composition_error_rad=plan.composition_error[1],
        unreachable_directions=list(plan.unreachable_directions),
        missing_directions=rows(plan.missing_directions.T) if plan.missing_directions.size else [],
        closest=None if plan.closest_pose is None else pose_out(plan.closest_pose),
        input_units=None,
        word=None,
        elapsed_s=elapsed_s,
    )


def run(request: PlanRequest, *, max_samples: int = DEFAULT_MAX_SAMPLES) -> PlanResponse:
    """Serve a plan request; domain problems raise :class:`DomainError` naming the field."""
    if request.start.velocity is not None or request.start.commands is not None:
        # a moving start: the re-plan's use-case, answered as a plan (docs/replanning.md)
        from service.usecases.replan import plan_from_moving_start

        return plan_from_moving_start(request, max_samples=max_samples)
    t0 = time.perf_counter()
    plant = to_plant(request)
    if isinstance(plant.actuators, PhysicalActuatorSet):
        # a propeller and fins: trims and maneuvers (planning.maneuvers), not kinematic
        # motions (their fields vanish at rest)
        from service.usecases.physical_plan import run_physical_plan

        return run_physical_plan(request, plant, max_samples=max_samples)
    constant_fields(plant.actuators, plant.vehicle)
    from service.usecases.physical_plan import no_cruise_for_kinematic

    no_cruise_for_kinematic(request.cruise_rpm, "plan")
    if request.limits is None:
        raise DomainError(
            "limits", "required for a kinematic plan: max_speed_mps and max_angular_rate_radps"
        )
    start = to_pose(request.start, "start")
    goal = to_pose(request.goal, "goal")
    limits = Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps)
    plan = plan_motion(
        plant,
        start,
        goal,
        limits,
        profile=request.profile,
        sample_dt_s=request.sample_dt_s,
        segment_budget=request.segment_budget,
        seed=request.seed,
        max_samples=max_samples,
        tracking=tracking_options(request.tracking),
    )
    return plan_response(
        plan, time.perf_counter() - t0, include_gains=request.tracking.include_gains
    )
