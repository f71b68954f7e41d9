"""``auvplan refine``: refine a motion by direct collocation on the full forced dynamics.

:func:`refinement_problem` turns a :class:`~service.schemas.refinements.RefineRequest`
into an :class:`ocp.problem.RefinementProblem` (and the kinematic plan used as warm
start, if any); :func:`run_refine` serves the request; :func:`refine_response` turns a
:class:`ocp.solution.RefinementResult` into its JSON schema.  The HTTP service runs
:func:`ocp.driver.refine` in a process pool on the same problem.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from models.dynamics import rest_state
from models.physical_actuators import RPM_PER_RAD_S, PhysicalActuatorSet
from models.plant import Plant
from models.se3 import rotation_to_quaternion, se3_distance
from models.trajectory import Trajectory
from models.trim import TRIM_EQUATIONS, TRIM_UNITS, Trim, straight_run_trim, turned
from models.vehicle import ModelError
from ocp.driver import refine, refine_from_both
from ocp.guess import nominal_commands
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem
from ocp.solution import RefinementResult
from ocp.verification import CollocationError
from service.adapter import (
    DomainError,
    check_refine_options,
    rows,
    to_actuators,
    to_pose,
    to_vehicle,
)
from service.commands.jsonio import add_input_argument, run_json_command
from service.commands.plan import samples_out, verification_out
from service.schemas.refinements import (
    CollocationErrorOut,
    CommandsOut,
    RefineRequest,
    RefineResponse,
)
from service.tracking_io import tracking_options, tracking_out

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

MAX_SAMPLES = 5000


def _estimated_duration(start: Array, goal: Array, speed_mps: float, rate_radps: float) -> float:
    """A rest-to-rest duration guess: the slower of translation and rotation at half
    the limits (a cubic profile peaks at 1.5 times its mean speed)."""
    distance, angle = se3_distance(start, goal)
    return float(max(2.0 * distance / speed_mps, 2.0 * angle / rate_radps, 5.0))


def _warm_plan(request: RefineRequest, plant: Plant) -> WarmStart:
    """The kinematic plan's samples, when the planner finds an exact plan (not flown:
    the refinement tracks its own result).

    Physical actuators have no kinematic plan (their fins act only at speed; the
    planner refuses them), so the plan comes from the reduced model
    (:func:`planning.reduced.reduced_plant`, the paper's ``T1..T3`` on the neutral
    vehicle without lift): its states start the OCP, with the physical actuators'
    nominal commands in place of its controls.  Between trim ends (``refine.trim_rpm``)
    the reduced model's rest-to-rest plan is no guess, and the forward-flight curve is
    used.  The note says which, and why."""
    if request.refine.warm_start == "none":
        return WarmStart(None, None)
    # a lifting vehicle with constant-field inputs plans on itself, as it always did
    physical = plant.actuators.is_physical
    if physical and request.refine.trim_rpm is not None:
        return WarmStart(
            None,
            "initial guess: the forward-flight curve from trim to trim; the reduced "
            "model's kinematic plans are rest-to-rest and are no guess between trim ends",
        )
    try:
        from planning.planner import Limits, PlanOptions, plan_motion
        from planning.reduced import reduced_plant
    except ImportError:  # planning not shipped in this build
        return WarmStart(None, None)
    reduced = reduced_plant(plant) if physical else None
    if physical and reduced is None:
        return WarmStart(None, "initial guess: the straight line (no actuator to plan with)")
    try:
        plan = plan_motion(
            reduced.plant if reduced is not None else plant,
            to_pose(request.start, "start"),
            to_pose(request.goal, "goal"),
            Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps),
            PlanOptions(
                profile=request.profile,
                segment_budget=request.segment_budget,
                seed=request.seed,
                verify=False,
            ),
        )
    except (ModelError, ValueError):
        return WarmStart(None, None)
    if reduced is None:
        return WarmStart(plan.samples if plan.planned else None, None)
    why = "physical actuators have no kinematic plan: fins act only at speed"
    if not plan.planned:
        return WarmStart(
            None,
            f"initial guess: the straight line; {why}, and the reduced model "
            f"({reduced.description}) has no plan either: {plan.reason}",
        )
    samples = plan.samples
    commands = np.tile(nominal_commands(plant.actuators), (len(samples.t_s), 1))
    return WarmStart(
        dataclasses.replace(samples, controls=commands),
        f"initial guess: the reduced model's kinematic plan ({why}); on "
        f"{reduced.description}: {plan.reason}; its states start the OCP, with the "
        "nominal commands (propellers at their nominal speed, fins at zero) as its controls",
    )


class WarmStart(NamedTuple):
    """The OCP's warm start (``None``: the cold start) and, for the result's notes, why
    it is what it is (``None``: nothing to say)."""

    trajectory: Trajectory | None
    note: str | None


class RefinementSetup(NamedTuple):
    problem: RefinementProblem
    options: RefineOptions
    warm: Trajectory | None
    warm_note: str | None


def _request_plant(request: RefineRequest) -> tuple[Plant, Array, Array]:
    """The request's plant and its start and goal poses (4x4); :class:`DomainError`
    naming the field for what the schema cannot check."""
    vehicle = to_vehicle(request.vehicle)
    # the input fields depend on the metric only, the same in either fluid
    actuators = to_actuators(request.actuators, vehicle)
    g_start = to_pose(request.start, "start")
    g_goal = to_pose(request.goal, "goal")
    spec = request.refine
    check_refine_options(spec)
    current = spec.current_mps if spec.current_mps is not None else request.current_ned_mps
    try:
        plant = Plant(vehicle, actuators, request.fluid, np.asarray(current, dtype=float))
    except ModelError as exc:  # the current: named as the refinement's, as it always was
        raise DomainError(f"refine.{exc.field}", exc.reason) from exc
    return plant, g_start, g_goal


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
            nominal = _estimated_duration(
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
        options = RefineOptions(
            intervals=spec.intervals,
            degree=spec.degree,
            scheme=spec.scheme,
            solver=spec.solver,
            tolerance=spec.tolerance,
            max_iterations=spec.max_iterations,
            max_cpu_s=spec.max_cpu_s,
            # the dense trajectory is the reference the client flies with the gains: at
            # most MAX_SAMPLES samples, so that the response carries all of it
            sample_dt_s=max(
                request.sample_dt_s or max(horizon.maximum_s / 200.0, 0.05),
                horizon.maximum_s / (MAX_SAMPLES - 1),
            ),
            tracking=tracking_options(request.tracking),
        )
    except ProblemError as exc:
        field = exc.field if exc.field.startswith(("start", "goal")) else f"refine.{exc.field}"
        raise DomainError(field, exc.reason) from exc
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        raise DomainError(f"refine.{field}", reason or str(exc)) from exc
    return RefinementSetup(problem, options, warm, warm_note)


def _no_trim_reason(trim: Trim, rpm: float) -> str:
    """Why there is no level straight run at ``rpm``, from the equations the trim leaves
    unbalanced.  Sideways (sway, yaw): nothing balances the side force and yaw moment,
    as without a rudder: the propeller's torque rolls the vehicle, its net buoyancy
    then pushes it sideways, and the sideslip that would hold that force turns it
    (``remus100-no-rudder`` from about 1200 rpm, rolled 3.5 deg and more: sway
    8.6e-3 m/s^2 left at 1444 rpm; below that its fins cannot hold the buoyancy).
    Otherwise the fins cannot hold the buoyancy at that speed (their lift grows with
    the square of the speed: ``remus100-fins`` at 600 rpm)."""
    left = trim.unbalanced()
    invalid = [TRIM_EQUATIONS[k] for k, v in enumerate(trim.residuals) if not np.isfinite(v)]
    if invalid:
        return (
            f"no level straight run at {rpm:g} rpm: the trim's equations do not evaluate to "
            f"finite numbers ({', '.join(invalid)})"
        )
    sideways = bool(left) and left[0] in ("sway", "yaw")
    why = (
        "nothing balances the side force and yaw moment (the propeller's torque rolls "
        "the vehicle and its net buoyancy pushes it sideways; a straight run needs a rudder)"
        if sideways
        else "the fins cannot hold the buoyancy at that speed"
    )
    named = ", ".join(
        f"{name} {trim.residuals[k]:.2g} {TRIM_UNITS[k]}"
        for name in left[:3]
        for k in [TRIM_EQUATIONS.index(name)]
    )
    if not named:
        # a trim without per-equation residuals (or none left above the tolerance while
        # the largest is not below it: NaN) cannot say which equations are unbalanced
        return f"no level straight run at {rpm:g} rpm: {why} (residual {trim.residual:.2g})"
    return f"no level straight run at {rpm:g} rpm: {why} (left unbalanced: {named})"


def _trim_beyond_margin(
    trim: Trim, actuators: PhysicalActuatorSet, rpm: float, margin: float
) -> str | None:
    """Why the trim's commands lie beyond the bounds a plan keeps to (``(1 -
    control_margin) max_controls``), or ``None``.  The ends of the refinement fly the
    trim's commands, so there the feedback would have nothing left: a vehicle behind
    the reference at the propeller's limit stays behind (docs/tracking.md, *The
    physical REMUS 100*)."""
    bounds = np.asarray(actuators.max_controls, dtype=float)
    allowed = (1.0 - margin) * bounds
    over = np.abs(trim.controls) > allowed * (1.0 + 1e-12)
    if not np.any(over):
        return None
    a = int(np.argmax(over))
    value = float(actuators.to_api(trim.controls)[a])
    limit, full = (float(actuators.to_api(b)[a]) for b in (allowed, bounds))
    unit = actuators.api_units[a] if actuators.api_units else ""
    name = actuators.names[a]
    needs = f"the trim at {rpm:g} rpm needs the {name} at {value:.4g} {unit}"
    if margin == 0.0:
        return f"{needs}, beyond its bound {full:.4g} {unit}"
    return (
        f"{needs}, beyond the {limit:.4g} {unit} a plan may use ({1 - margin:.0%} of its "
        f"{full:.4g} {unit} bound with refine.control_margin {margin:g}, the rest kept for "
        "the feedback): "
        "a lower trim leaves the feedback its share; control_margin 0 plans on the whole "
        "bound"
    )


def _trim_ends(
    request: RefineRequest, plant: Plant, g_start: Array, g_goal: Array
) -> tuple[Array, Array]:
    """Start and goal on the level straight-run trim at ``refine.trim_rpm`` (of the
    plant's dynamics: the vehicle without drag in the ideal fluid)."""
    spec = request.refine
    actuators = plant.actuators
    if not isinstance(actuators, PhysicalActuatorSet) or not actuators.propellers:
        raise DomainError(
            "refine.trim_rpm", "needs physical actuators with a propeller (e.g. remus100-fins)"
        )
    if actuators.commanded[0] is not actuators.propellers[0]:
        raise DomainError("refine.trim_rpm", "the propeller must be the first actuator")
    assert spec.trim_rpm is not None
    trim = straight_run_trim(plant.dynamics, spec.trim_rpm / RPM_PER_RAD_S)
    if not trim.residual < 1e-8:
        raise DomainError("refine.trim_rpm", _no_trim_reason(trim, spec.trim_rpm))
    beyond = _trim_beyond_margin(trim, actuators, spec.trim_rpm, spec.control_margin)
    if beyond is not None:
        raise DomainError("refine.trim_rpm", beyond)
    if float(np.linalg.norm(trim.state[7:10])) > request.limits.max_speed_mps:
        raise DomainError(
            "limits.max_speed_mps",
            f"below the trim speed {np.linalg.norm(trim.state[7:10]):.3g} m/s at "
            f"{spec.trim_rpm:g} rpm",
        )
    ends = []
    for g in (g_start, g_goal):
        heading = float(np.arctan2(g[1, 0], g[0, 0]))
        ends.append(turned(trim, g[:3, 3], heading))
    return ends[0], ends[1]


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


def run_refine(request: RefineRequest) -> RefineResponse:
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


def _handle(args: argparse.Namespace) -> int:
    return run_json_command(args, RefineRequest, run_refine)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "refine",
        help="direct-collocation refinement on the full forced dynamics with actuator limits",
    )
    add_input_argument(parser)
    parser.set_defaults(handler=_handle)
