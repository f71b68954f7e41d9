"""``POST /v1/replans``: the use-case of a re-plan (:mod:`planning.replan`), the only place
that turns its schema into the library's objects and the answer back.

Physical sets answer with the plan of :func:`planning.replan.replan_physical` (as
``POST /v1/plans`` gives a physical plan, commands in rpm and degrees) and the crippled
set's analysis and alternatives; the reduced models with the stop and the kinematic plan
of :func:`planning.replan.replan_kinematic`, as one reference.  An answer about the
vehicle (planned, unreachable, unflyable) is the response; a request that names no
re-plan (commands for a reduced model, the wrong number of them, a command beyond its
bound, no limits for a reduced model) is a :class:`DomainError` naming the field.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from models.physical_actuators import DEG_PER_RAD, PhysicalActuatorSet
from models.plant import Plant
from models.se3 import rotation_to_quaternion
from models.trajectory import Trajectory
from planning.planner import Limits
from planning.replan import KinematicReplan, MovingStart, Replan, replan_kinematic, replan_physical
from service.schemas.plans import PlanRequest, PlanResponse
from service.schemas.replans import (
    AlternativeOut,
    CrippledOut,
    ReplanRequest,
    ReplanResponse,
    StopOut,
    TrimOut,
)
from service.usecases.convert import DomainError, constant_fields, rows, to_plant, to_pose
from service.usecases.physical_plan import physical_plan_options, physical_plan_response
from service.usecases.plan import DEFAULT_MAX_SAMPLES, plan_response, samples_out
from service.usecases.tracking_io import tracking_options


def _commands(request: ReplanRequest, actuators: PhysicalActuatorSet) -> np.ndarray | None:
    """``start.commands`` in SI, checked against the set's commands and bounds."""
    given = request.start.commands
    if given is None:
        return None
    if len(given) != actuators.size:
        raise DomainError(
            "start.commands",
            f"one per command of the set ({', '.join(actuators.names)}): {actuators.size}, "
            f"got {len(given)}",
        )
    bounds = actuators.max_controls * actuators.api_per_internal
    for name, unit, value, bound in zip(
        actuators.names, actuators.api_units, given, bounds, strict=True
    ):
        if abs(value) > bound * (1 + 1e-12):
            raise DomainError(
                "start.commands", f"{name} at {value:g} {unit} is beyond its bound {bound:g}"
            )
    return np.asarray(actuators.from_api(given), dtype=float)


def _analysis_out(replan: Replan, actuators: PhysicalActuatorSet) -> CrippledOut | None:
    a = replan.analysis
    if a is None:
        return None
    per_internal = np.asarray(actuators.api_per_internal, dtype=float)
    trims = [
        TrimOut(
            name=name,
            turn_rate_deg_s=t.turn_rate_rad_s * DEG_PER_RAD,
            radius_m=t.radius_m if math.isfinite(t.radius_m) else None,
            depth_rate_mps=t.depth_rate_mps,
            commands=[float(c) for c in t.controls * per_internal]
            if len(t.controls) == len(per_internal)
            else [float(c) for c in t.api_commands],
        )
        for name, t in a.trims.items()
    ]
    return CrippledOut(
        failures=list(a.failures),
        lost=list(a.lost),
        remaining=list(a.remaining),
        trims=trims,
        radius_against_rpm={f"{rpm:g}": r for rpm, r in a.radii_m.items()},
        reachable=a.reachable,
    )


def _alternatives_out(replan: Replan) -> list[AlternativeOut]:
    return [
        AlternativeOut(
            kind=a.kind,
            description=a.description,
            position=None if a.position_m is None else [float(v) for v in a.position_m],
            radius_m=a.radius_m,
            turn_rate_deg_s=None if a.turn_rate_rad_s is None else a.turn_rate_rad_s * DEG_PER_RAD,
            depth_rate_mps=a.depth_rate_mps,
            duration_s=a.duration_s,
            flown=a.flown,
        )
        for a in replan.alternatives
    ]


def _at_start(start: MovingStart, actuators: PhysicalActuatorSet) -> Trajectory:
    """One sample: the given state (no plan was composed)."""
    x = np.zeros(13)
    x[0:3] = start.pose[:3, 3]
    x[3:7] = rotation_to_quaternion(start.pose[:3, :3])
    if start.velocity is not None:
        x[7:13] = start.velocity
    controls = np.zeros((1, actuators.size)) if start.commands is None else start.commands[None]
    return Trajectory(np.zeros(1), x[None, 0:3], x[None, 3:7], x[None, 7:13],
                      controls * actuators.api_per_internal)  # fmt: skip


def _physical(
    request: ReplanRequest, plant: Plant, actuators: PhysicalActuatorSet, t0: float,
    max_samples: int,
) -> ReplanResponse:  # fmt: skip
    start = MovingStart(
        to_pose(request.start, "start"),
        None if request.start.velocity is None else np.asarray(request.start.velocity, float),
        _commands(request, actuators),
    )
    goal = to_pose(request.goal, "goal")
    free = request.goal.quaternion is None and request.goal.euler_deg is None
    replan = replan_physical(plant, start, goal, free, physical_plan_options(request))
    extras: dict[str, Any] = {
        "status": replan.status,
        "reason": replan.reason,
        "analysis": _analysis_out(replan, actuators),
        "alternatives": _alternatives_out(replan),
        "heading_free": free,
    }
    elapsed = time.perf_counter() - t0
    if replan.plan is not None:
        base = physical_plan_response(
            replan.plan, actuators, elapsed, include_gains=request.tracking.include_gains,
            max_samples=max_samples,
        )  # fmt: skip
        return ReplanResponse(**{**dict(base), **extras})
    return ReplanResponse(
        input_names=list(actuators.names), input_fields=[], input_units=list(actuators.api_units),
        segments=[], samples=samples_out(_at_start(start, actuators)), tracking=None,
        verification=None, total_duration_s=0.0, sample_dt_s=0.0, composition_error_m=0.0,
        composition_error_rad=0.0, elapsed_s=elapsed, **extras,
    )  # fmt: skip


def _stop_out(answer: KinematicReplan) -> StopOut | None:
    stop = answer.stop
    if stop is None:
        return None
    T, L = stop.duration_s, stop.speed
    # s'' = -2L/T (1 - t/T), s'^2 = L^2 (1 - t/T)^4: ascending powers of t
    accel = np.array([-2.0 * L / T, 2.0 * L / T**2, 0.0, 0.0, 0.0])
    square = L**2 * np.array([math.comb(4, k) * (-1.0 / T) ** k for k in range(5)])
    coefficients = np.outer(stop.alpha, accel) + np.outer(stop.beta, square)
    return StopOut(
        field=[float(v) for v in stop.field], speed=L, duration_s=T, extent=stop.extent,
        coefficients=rows(coefficients), binding_limit=stop.binding,
        decoupling_residual=stop.decoupling_residual,
        end=[float(v) for v in stop.end_pose[:3, 3]],
    )  # fmt: skip


def _kinematic(request: ReplanRequest, plant: Plant, t0: float) -> ReplanResponse:
    if request.start.commands is not None:
        raise DomainError(
            "start.commands", "only for physical actuators: a reduced model's controls follow "
            "from its velocity (the stop's)",
        )  # fmt: skip
    if request.limits is None:
        raise DomainError(
            "limits", "required for a kinematic plan: max_speed_mps and max_angular_rate_radps"
        )
    if request.cruise_rpm is not None:
        raise DomainError("cruise_rpm", "only for physical actuators (a propeller and fins)")
    actuators = constant_fields(plant.actuators, plant.vehicle)
    plant = dataclasses.replace(plant, actuators=actuators)
    limits = Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps)
    answer = replan_kinematic(
        plant, to_pose(request.start, "start"), request.start.velocity,
        to_pose(request.goal, "goal"), limits, tracking_options(request.tracking),
    )  # fmt: skip
    elapsed = time.perf_counter() - t0
    extras: dict[str, Any] = {
        "status": answer.status,
        "reason": answer.reason,
        "stop": _stop_out(answer),
        "start_decoupling_residual": answer.start_decoupling_residual,
        "heading_free": request.goal.quaternion is None and request.goal.euler_deg is None,
    }
    plan = answer.plan
    if plan is None:
        return ReplanResponse(
            input_names=list(actuators.names), input_fields=rows(actuators.fields.T),
            segments=[], samples=samples_out(Trajectory(np.zeros(0), np.zeros((0, 3)),
            np.zeros((0, 4)), np.zeros((0, 6)), np.zeros((0, actuators.size)))), tracking=None,
            verification=None, total_duration_s=0.0, sample_dt_s=0.0, composition_error_m=0.0,
            composition_error_rad=0.0, elapsed_s=elapsed, **extras,
        )  # fmt: skip
    shift = 0.0 if answer.stop is None else answer.stop.duration_s
    if answer.reference is not None and answer.stop is not None:
        plan = dataclasses.replace(
            plan, samples=answer.reference, tracking=answer.tracking,
            tracking_verification=answer.tracking_verification, verification=None,
            total_duration_s=plan.total_duration_s + shift,
            segments=tuple(dataclasses.replace(s, t_start_s=s.t_start_s + shift)
                           for s in plan.segments),
        )  # fmt: skip
    base = plan_response(plan, elapsed, include_gains=request.tracking.include_gains)
    return ReplanResponse(**{**dict(base), **extras})


def run(request: ReplanRequest, *, max_samples: int = DEFAULT_MAX_SAMPLES) -> ReplanResponse:
    """Serve a re-plan request (:mod:`service.usecases.replan`)."""
    t0 = time.perf_counter()
    plant = to_plant(request)
    if isinstance(plant.actuators, PhysicalActuatorSet):
        return _physical(request, plant, plant.actuators, t0, max_samples)
    return _kinematic(request, plant, t0)


def plan_from_moving_start(
    request: PlanRequest, *, max_samples: int = DEFAULT_MAX_SAMPLES
) -> PlanResponse:
    """``POST /v1/plans`` (and so every plan export) from a moving start: the re-plan of
    the same request, its goal's attitude as given (a plan's goal is a pose), answered as
    a plan (the analysis and alternatives are the re-plan's to give)."""
    body = request.model_dump(mode="json")
    if request.goal.quaternion is None and request.goal.euler_deg is None:
        body["goal"]["euler_deg"] = [0.0, 0.0, 0.0]  # a plan's goal: the identity attitude
    replan = run(ReplanRequest.model_validate(body), max_samples=max_samples)
    fields = set(PlanResponse.model_fields)
    return PlanResponse.model_validate({k: v for k, v in dict(replan).items() if k in fields})


__all__ = ["plan_from_moving_start", "run"]
