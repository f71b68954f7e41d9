"""The refinement's choices of warm start and of trim ends.

:func:`warm_plan` chooses the OCP's initial guess: the kinematic plan of the plant (or,
for physical actuators, of the reduced model, with the nominal commands as controls),
or the cold start, and says why.  :func:`trim_ends` puts a refinement's start and goal
on the level straight-run trim at a propeller speed, refusing a trim the plan cannot
fly from (none at that speed, or commands beyond the share of the bounds a plan may
use, or faster than the speed limit).

The kinematic planner lives in :mod:`planning`, beside this package, not below it: the
caller passes it in (``planner``, ``reduce``), so that ``ocp`` imports no planner.
Errors are :class:`ocp.problem.ProblemError` naming the option (``trim_rpm``,
``max_speed_mps``); the service re-roots them under its request's fields.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from models.physical_actuators import RPM_PER_RAD_S, PhysicalActuatorSet
from models.plant import Plant
from models.se3 import se3_distance
from models.trajectory import Trajectory
from models.trim import TRIM_EQUATIONS, TRIM_UNITS, Trim, straight_run_trim, turned
from models.vehicle import ModelError
from ocp.guess import nominal_commands
from ocp.problem import ProblemError

Array = NDArray[np.float64]

WarmStartMode = Literal["none", "plan", "best"]


class WarmStart(NamedTuple):
    """The OCP's warm start (``None``: the cold start) and, for the result's notes, why
    it is what it is (``None``: nothing to say)."""

    trajectory: Trajectory | None
    note: str | None


class KinematicPlan(Protocol):
    """What :func:`warm_plan` reads of a kinematic plan (:class:`planning.planner.Plan`)."""

    @property
    def planned(self) -> bool: ...

    @property
    def samples(self) -> Trajectory: ...

    @property
    def reason(self) -> str: ...


class ReducedPlant(Protocol):
    """What :func:`warm_plan` reads of a reduced model
    (:class:`planning.reduced.ReducedPlant`)."""

    @property
    def plant(self) -> Plant: ...

    @property
    def description(self) -> str: ...


def estimated_duration(start: Array, goal: Array, speed_mps: float, rate_radps: float) -> float:
    """A rest-to-rest duration guess (s) between two 4x4 configurations (NED): the
    slower of translation and rotation at half the limits (m/s, rad/s; a cubic profile
    peaks at 1.5 times its mean speed), at least 5 s."""
    distance, angle = se3_distance(start, goal)
    return float(max(2.0 * distance / speed_mps, 2.0 * angle / rate_radps, 5.0))


def warm_plan(
    plant: Plant,
    mode: WarmStartMode,
    *,
    trim_ends: bool,
    planner: Callable[[Plant], KinematicPlan] | None,
    reduce: Callable[[Plant], ReducedPlant | None] | None,
) -> WarmStart:
    """The kinematic plan's samples, when the planner finds an exact plan (not flown:
    the refinement tracks its own result).

    Physical actuators have no kinematic plan (their fins act only at speed; the
    planner refuses them), so the plan comes from the reduced model (``reduce``:
    :func:`planning.reduced.reduced_plant`, the paper's ``T1..T3`` on the neutral
    vehicle without lift): its states start the OCP, with the physical actuators'
    nominal commands in place of its controls.  Between trim ends (``trim_ends``) the
    reduced model's rest-to-rest plan is no guess, and the forward-flight curve is
    used.  The note says which, and why.

    Parameters
    ----------
    plant : Plant
        The refinement's plant.
    mode : {"none", "plan", "best"}
        The request's warm start; ``"none"`` is the cold start.
    trim_ends : bool
        The refinement starts and ends on a trim (``refine.trim_rpm``).
    planner : callable or None
        The kinematic plan of a plant from the refinement's start to its goal (poses
        and limits bound by the caller); None: no planner in this build.
    reduce : callable or None
        The reduced model of a plant with physical actuators, or None when it has no
        actuator to plan with.
    """
    if mode == "none":
        return WarmStart(None, None)
    # a lifting vehicle with constant-field inputs plans on itself, as it always did
    physical = plant.actuators.is_physical
    if physical and trim_ends:
        return WarmStart(
            None,
            "initial guess: the forward-flight curve from trim to trim; the reduced "
            "model's kinematic plans are rest-to-rest and are no guess between trim ends",
        )
    if planner is None or reduce is None:  # planning not shipped in this build
        return WarmStart(None, None)
    reduced = reduce(plant) if physical else None
    if physical and reduced is None:
        return WarmStart(None, "initial guess: the straight line (no actuator to plan with)")
    try:
        plan = planner(reduced.plant if reduced is not None else plant)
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


def no_trim_reason(trim: Trim, rpm: float) -> str:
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


def trim_beyond_margin(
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


def trim_ends(
    plant: Plant,
    g_start: Array,
    g_goal: Array,
    *,
    rpm: float,
    control_margin: float,
    max_speed_mps: float,
) -> tuple[Array, Array]:
    """Start and goal states (13-vectors) on the level straight-run trim at ``rpm`` (of
    the plant's dynamics: the vehicle without drag in the ideal fluid), at the
    positions and headings of the 4x4 configurations ``g_start`` and ``g_goal`` (NED).

    Raises
    ------
    ProblemError
        ``trim_rpm``: the actuators have no leading propeller, there is no trim at that
        speed, or its commands pass the ``(1 - control_margin)`` share of their bounds;
        ``max_speed_mps``: the trim is faster than the speed limit (m/s).
    """
    actuators = plant.actuators
    if not isinstance(actuators, PhysicalActuatorSet) or not actuators.propellers:
        raise ProblemError(
            "trim_rpm", "needs physical actuators with a propeller (e.g. remus100-fins)"
        )
    if actuators.commanded[0] is not actuators.propellers[0]:
        raise ProblemError("trim_rpm", "the propeller must be the first actuator")
    trim = straight_run_trim(plant.dynamics, rpm / RPM_PER_RAD_S)
    if not trim.residual < 1e-8:
        raise ProblemError("trim_rpm", no_trim_reason(trim, rpm))
    beyond = trim_beyond_margin(trim, actuators, rpm, control_margin)
    if beyond is not None:
        raise ProblemError("trim_rpm", beyond)
    if float(np.linalg.norm(trim.state[7:10])) > max_speed_mps:
        raise ProblemError(
            "max_speed_mps",
            f"below the trim speed {np.linalg.norm(trim.state[7:10]):.3g} m/s at {rpm:g} rpm",
        )
    ends = []
    for g in (g_start, g_goal):
        heading = float(np.arctan2(g[1, 0], g[0, 0]))
        ends.append(turned(trim, g[:3, 3], heading))
    return ends[0], ends[1]
