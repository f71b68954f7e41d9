"""The refinement use-case (``POST /v1/refinements``, a job; ``auvplan refine``):
refine a motion by direct collocation on the full forced dynamics.

:func:`refinement_problem` turns a :class:`~service.schemas.refinements.RefineRequest`
into an :class:`ocp.problem.RefinementProblem` (and the warm start
:func:`ocp.warm_plan.warm_plan` chooses); :func:`run` serves the request;
:func:`refine_response` turns a :class:`ocp.solution.RefinementResult` into its JSON
schema; :func:`job_error` is the job's judge.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from models.dynamics import rest_state
from models.physical_actuators import PhysicalActuatorSet
from models.plant import Plant
from models.se3 import rotation_to_quaternion
from models.trajectory import Trajectory
from ocp.driver import refine, refine_from_both
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem
from ocp.solution import RefinementResult
from ocp.verification import CollocationError
from ocp.warm_plan import WarmStart, estimated_duration, trim_ends, warm_plan
from service.schemas.refinements import (
    CollocationErrorOut,
    CommandsOut,
    RefineRequest,
    RefineResponse,
)
from service.usecases.convert import (
    DomainError,
    check_refine_options,
    rows,
    to_plant,
    to_pose,
    to_refine_options,
)
from service.usecases.plan import samples_out, verification_out
from service.usecases.tracking_io import tracking_out

if TYPE_CHECKING:
    from planning.planner import Plan

Array = NDArray[np.float64]
JSON = dict[str, Any]
log = logging.getLogger(__name__)

MAX_SAMPLES = 5000


class RefinementSetup(NamedTuple):
    problem: RefinementProblem
    options: RefineOptions
    warm: Trajectory | None
    warm_note: str | None


def _request_plant(request: RefineRequest) -> tuple[Plant, Array, Array]:
    """The request's plant and its start and goal poses (4x4); :class:`DomainError`
    naming the field for what the schema cannot check."""
    spec = request.refine
    current = spec.current_mps if spec.current_mps is not None else request.current_ned_mps
    # the current: named as the refinement's, as it always was
    plant = to_plant(request, current=current, root="refine")
    g_start = to_pose(request.start, "start")
    g_goal = to_pose(request.goal, "goal")
    check_refine_options(spec)
    return plant, g_start, g_goal


def _warm_plan(request: RefineRequest, plant: Plant) -> WarmStart:
    """The request's warm start (:func:`ocp.warm_plan.warm_plan`), the kinematic
    planner bound to its start, goal, limits, profile, budget and seed."""
    try:
        from planning.planner import Limits, PlanOptions, plan_motion
        from planning.reduced import reduced_plant
    except ImportError:  # planning not shipped in this build
        return warm_plan(
            plant, request.refine.warm_start, trim_ends=False, planner=None, reduce=None
        )
    limits = Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps)

    def planner(on: Plant) -> Plan:
        return plan_motion(
            on,
            to_pose(request.start, "start"),
            to_pose(request.goal, "goal"),
            limits,
            PlanOptions(
                profile=request.profile,
                segment_budget=request.segment_budget,
                seed=request.seed,
                verify=False,
            ),
        )

    return warm_plan(
        plant,
        request.refine.warm_start,
        trim_ends=request.refine.trim_rpm is not None,
        planner=planner,
        reduce=reduced_plant,
    )


# The request field of each option :func:`ocp.warm_plan.trim_ends` may refuse.
_TRIM_FIELDS = {"trim_rpm": "refine.trim_rpm", "max_speed_mps": "limits.max_speed_mps"}


def _trim_ends(
    request: RefineRequest, plant: Plant, g_start: Array, g_goal: Array
) -> tuple[Array, Array]:
    """Start and goal on the level straight-run trim at ``refine.trim_rpm``
    (:func:`ocp.warm_plan.trim_ends`); :class:`DomainError` naming the request's field."""
    spec = request.refine
    assert spec.trim_rpm is not None
    try:
        return trim_ends(
            plant,
            g_start,
            g_goal,
            rpm=spec.trim_rpm,
            control_margin=spec.control_margin,
            max_speed_mps=request.limits.max_speed_mps,
        )
    except ProblemError as exc:
        raise DomainError(_TRIM_FIELDS.get(exc.field, f"refine.{exc.field}"), exc.reason) from exc


def check_trim(request: RefineRequest) -> None:
    """:class:`DomainError` for a ``refine.trim_rpm`` that gives no trim the plan can
    start and end on (none at that rpm, or one beyond the bounds a plan may use, or
    faster than the speed limit): checked when the job is asked for, so that it is a
    422 of the request, not a failed job (a trim is a least-squares solve of
    milliseconds)."""
    if request.refine.trim_rpm is None:
        return
    plant, g_start, g_goal = _request_plant(request)
    try:
        _trim_ends(request, plant, g_start, g_goal)
    except DomainError:
        raise
    except Exception:  # noqa: BLE001 - a pre-check: the job meets it again and fails with it
        log.warning("trim check of a refinement request failed; left to the job", exc_info=True)


def refinement_problem(request: RefineRequest) -> RefinementSetup:
    """The library problem, options and warm start of a request (and why that warm
    start); :class:`DomainError` naming the field for what the schema cannot check.

    The plant's fluid is the request's: in the ideal fluid the refinement, its
    re-simulation and its tracking all act on the vehicle without drag (and lift),
    ``plant.model_vehicle`` (see :class:`ocp.problem.RefinementProblem`)."""
    plant, g_start, g_goal = _request_plant(request)
    actuators = plant.actuators
    spec = request.refine
    warm, warm_note = _warm_plan(request, plant)
    start_state = rest_state(g_start[:3, 3], rotation_to_quaternion(g_start[:3, :3]))
    goal_state = rest_state(g_goal[:3, 3], rotation_to_quaternion(g_goal[:3, :3]))
    if spec.trim_rpm is not None:
        start_state, goal_state = _trim_ends(request, plant, g_start, g_goal)

    free = spec.objective != "energy"
    if spec.horizon_s is None:
        if warm is not None:
            nominal = float(warm.t_s[-1] - warm.t_s[0])
        elif spec.trim_rpm is not None:  # flown forward: about 1.5 times the chord at speed
            chord = float(np.linalg.norm(g_goal[:3, 3] - g_start[:3, 3]))
            nominal = max(1.5 * chord / max(float(start_state[7]), 0.1), 10.0)
        else:
            nominal = estimated_duration(
                g_start, g_goal, request.limits.max_speed_mps, request.limits.max_angular_rate_radps
            )
        horizon = Horizon(0.2 * nominal, 2.0 * nominal, nominal) if free else Horizon.fixed(nominal)
    elif isinstance(spec.horizon_s, list):
        horizon = Horizon(spec.horizon_s[0], spec.horizon_s[1])
    else:
        horizon = Horizon.fixed(spec.horizon_s)
    if spec.objective == "time" and horizon.is_fixed:
        raise DomainError("refine.horizon_s", "a time-optimal refinement needs [min, max]")
    rates = spec.max_control_rates
    if rates is not None and len(rates) != actuators.size:
        raise DomainError("refine.max_control_rates", f"need one rate per input ({actuators.size})")
    if rates is not None and isinstance(actuators, PhysicalActuatorSet):
        rates = list(actuators.from_api(rates))  # rpm/s, deg/s to rad/s^2, rad/s
    band = None if spec.depth_band_m is None else (spec.depth_band_m[0], spec.depth_band_m[1])
    try:
        problem = RefinementProblem(
            plant=plant,
            start=start_state,
            goal=goal_state,
            horizon=horizon,
            objective=Objective(spec.objective, time_weight=spec.time_weight),
            limits=PathLimits(
                depth_band_m=band,
                max_speed_mps=request.limits.max_speed_mps,
                max_control_rates=None if rates is None else tuple(rates),
                control_margin=spec.control_margin,
            ),
        )
        options = to_refine_options(
            spec,
            # the dense trajectory is the reference the client flies with the gains: at
            # most MAX_SAMPLES samples, so that the response carries all of it
            sample_dt_s=max(
                request.sample_dt_s or max(horizon.maximum_s / 200.0, 0.05),
                horizon.maximum_s / (MAX_SAMPLES - 1),
            ),
            tracking=request.tracking,
        )
    except ProblemError as exc:
        if exc.field.startswith(("start", "goal")):  # the request's own start and goal
            raise
        raise exc.under("refine") from exc
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        raise DomainError(f"refine.{field}", reason or str(exc)) from exc
    return RefinementSetup(problem, options, warm, warm_note)


def commands_out(result: RefinementResult, actuators: Any) -> CommandsOut | None:
    if not isinstance(actuators, PhysicalActuatorSet):
        return None
    api = actuators.to_api(result.grid.controls)
    return CommandsOut(
        units=list(actuators.api_units),
        t_s=np.asarray(result.grid.t_s, dtype=float).tolist(),
        commanded=rows(api),
        effective=rows(api),
    )


def refine_response(
    result: RefinementResult,
    input_names: tuple[str, ...],
    elapsed_s: float,
    actuators: Any = None,
    *,
    include_gains: bool = True,
) -> RefineResponse:
    v = result.verification if result.verification and result.verification.success else None
    dense, grid, controller = result.dense, result.grid, result.tracking
    units = None
    if isinstance(actuators, PhysicalActuatorSet):
        # the API's units (rpm, deg): the feedforward, the gains and bounds alike, so a
        # client runs the law in the commands' own units (a positive scaling commutes
        # with the clip: the same commands the closed loop flew in SI)
        scale = actuators.api_per_internal
        units = list(actuators.api_units)
        dense = dataclasses.replace(dense, controls=dense.controls * scale)
        grid = dataclasses.replace(grid, controls=grid.controls * scale)
        controller = None if controller is None else controller.in_units(scale)
    return RefineResponse(
        status=result.status,
        solver_status=result.solver_status,
        solver=result.solver,  # type: ignore[arg-type]
        solver_options=result.solver_options,
        objective=_finite(result.objective),
        iterations=result.iterations,
        build_time_s=result.build_time_s,
        solve_time_s=result.solve_time_s,
        cache_hit=result.cache_hit,
        max_violation=_finite(result.max_violation),
        horizon_s=result.horizon_s,
        intervals=result.intervals,
        degree=result.degree,
        scheme=result.scheme,
        warm_started=result.warm_started,
        input_names=list(input_names),
        input_units=units if units is not None else _units(actuators, len(input_names)),
        samples=samples_out(dense),
        grid=samples_out(grid),
        tracking=tracking_out(controller, include_gains, units),
        verification=verification_out(v, result.tracking_verification, result.tracking),
        max_quaternion_norm_error=_finite(result.max_quaternion_norm_error),
        collocation_error=collocation_error_out(result.collocation_error),
        commands=commands_out(result, actuators),
        notes=list(result.notes),
        elapsed_s=elapsed_s,
    )


def collocation_error_out(local: CollocationError | None) -> CollocationErrorOut | None:
    if local is None:
        return None

    def number(value: float) -> float | None:
        return float(value) if np.isfinite(value) else None

    return CollocationErrorOut(
        position_m=number(local.position_m),
        attitude_rad=number(local.attitude_rad),
        interval=local.interval,
        at_s=local.at_s,
    )


def _units(actuators: Any, m: int) -> list[str]:
    units = getattr(actuators, "units", None)
    return list(units) if units is not None and len(units) == m else [""] * m


def _finite(value: float) -> float:
    """JSON has no NaN or infinity: such values become -1 (documented as 'none')."""
    return float(value) if np.isfinite(value) else -1.0


def run(request: RefineRequest) -> RefineResponse:
    """Serve a refine request; domain problems raise :class:`DomainError`."""
    t0 = time.perf_counter()
    problem, options, warm, warm_note = refinement_problem(request)
    if request.refine.warm_start == "best" and warm is not None:
        result = refine_from_both(problem, options, warm)
    else:
        # "best" without a kinematic plan has only the straight line to start from
        result = refine(problem, options, warm_start=warm)
    if warm_note is not None:
        result = dataclasses.replace(result, notes=(warm_note, *result.notes))
    return refine_response(
        result,
        problem.actuators.names,
        time.perf_counter() - t0,
        problem.actuators,
        include_gains=request.tracking.include_gains,
    )


def job_error(result: JSON) -> JSON | None:
    """A refinement that ran but did not solve fails its job, keeping the result (the
    solver's last iterate, for diagnosis): infeasible, iteration or time limit."""
    status = str(result.get("status", "failed"))
    if status == "solved":
        return None
    titles = {
        "infeasible": "the refinement is infeasible under the limits given",
        "iteration_limit": "the solver reached its iteration limit before converging",
        "time_limit": "the solver reached its CPU-time limit before converging",
    }
    detail = f"{titles.get(status, 'the solver failed')} (solver status: "
    detail += f"{result.get('solver_status', '?')})"
    field = "body.refine" if status != "infeasible" else None
    # infeasible within the share of the bounds the plan may use: the margin is the
    # limit to change (ocp.driver's note says so)
    margin = [n for n in result.get("notes") or () if str(n).startswith("infeasible within")]
    if status == "infeasible" and margin:
        detail, field = f"{detail}: {margin[0]}", "body.refine.control_margin"
    return {
        "type": f"/problems/refinement-{status.replace('_', '-')}",
        "detail": detail,
        "field": field,
    }
