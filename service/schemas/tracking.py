"""Schemas of the tracking feedback that comes with every plan, survey leg and
refinement, and of its closed-loop verification.

The law (part of the API): with the reference pose ``(p_r, R_r)``, body velocity
``(nu_r, Omega_r)`` and feedforward ``u_r`` (the ``samples``, interpolated linearly in
time, quaternions normalised), the error state is
``e = [R_r^T (p - p_r), log(R_r^T R), nu - nu_r, Omega - Omega_r]`` (12 numbers, in
this order: m, rad, m/s, rad/s, all in the reference's body frame) and the command is
``u = clip(u_r - K(t) e, -max_controls, +max_controls)`` with ``K(t) = gains[k]`` on
``[t_s[k], t_s[k+1])`` (the last gain after the end), evaluated continuously.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, ValidationInfo, field_validator
from pydantic.json_schema import JsonDict

from service.schemas.common import FiniteFloat, RequestModel, StrictModel
from tracking.errors import ERROR_NAMES, ERROR_STATE_TEXT, ERROR_UNITS, LAW_TEXT


class TrackingWeightsSpec(RequestModel):
    """Bryson's-rule tolerances of the LQR: the deviation one unit of cost stands for."""

    position_m: FiniteFloat = Field(
        default=0.2, ge=1e-6, le=1e6, description="position tolerance (m)"
    )
    attitude_deg: FiniteFloat = Field(
        default=3.0, ge=1e-6, le=180, description="attitude tolerance (deg)"
    )
    speed_mps: FiniteFloat = Field(
        default=0.2, ge=1e-6, le=100, description="body-speed tolerance (m/s)"
    )
    rate_degps: FiniteFloat = Field(
        default=10.0, ge=1e-6, le=3600, description="angular-rate tolerance (deg/s)"
    )
    control_fraction: FiniteFloat = Field(
        default=1.0,
        ge=1e-6,
        le=1e6,
        description="control tolerance as a fraction of each bound (smaller: gentler)",
    )


Scales = Annotated[list[FiniteFloat], Field(min_length=2, max_length=2)]


def _scales_schema(floor: float) -> JsonDict:
    """The rule ``floor <= lo <= 1 <= hi <= 100`` in the JSON Schema too (prefixItems),
    so that a generated client does not build a box the validator refuses."""
    return {
        "prefixItems": [
            {"type": "number", "minimum": floor, "maximum": 1.0},
            {"type": "number", "minimum": 1.0, "maximum": 100.0},
        ]
    }


class UncertaintySpec(RequestModel):
    """The box of models every plan is flown across (scales of the nominal model's
    coefficients, ``[lo, hi]`` with ``lo <= 1 <= hi``): its 4 corners (8 with
    ``added_mass_scale``) and its centre are closed-loop cases, and the margin says how
    far it may be grown or must be shrunk about the nominal model and still hold."""

    drag_scale: Scales = Field(
        default_factory=lambda: [0.75, 1.3],
        description="scales of every quadratic drag coefficient (diagonal and cross)",
        json_schema_extra=_scales_schema(0.0),
    )
    inertia_scale: Scales = Field(
        default_factory=lambda: [0.92, 1.08],
        description="scales of the translational inertia with its added mass (the "
        "metric's translational block); with added_mass_scale, of the rigid body's mass",
        json_schema_extra=_scales_schema(0.1),
    )
    added_mass_scale: Scales | None = Field(
        default=None,
        description="scales of the whole added-mass matrix (null: not apart)",
        json_schema_extra=_scales_schema(0.1),
    )
    margin: bool = Field(
        default=True,
        description="search the margin (by bisection on the worst corner, about 4 to 13 "
        "more flights a plan); false: the box's own cases only",
    )

    @field_validator("drag_scale", "inertia_scale", "added_mass_scale")
    @classmethod
    def _holds_nominal(cls, value: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if value is None:
            return value
        lo, hi = value
        if not lo <= 1.0 <= hi:
            raise ValueError(f"must hold the nominal model: lo <= 1 <= hi (got [{lo}, {hi}])")
        floor = 0.0 if info.field_name == "drag_scale" else 0.1
        if lo < floor:
            raise ValueError(f"lo must be at least {floor:g}")
        if hi > 100.0:
            raise ValueError("hi must be at most 100")
        return value


class TrackingSpec(RequestModel):
    """How the feedback is designed and verified, and what the response carries."""

    weights: TrackingWeightsSpec = Field(default_factory=lambda: TrackingWeightsSpec())
    goal_tolerance_m: FiniteFloat = Field(
        default=0.01,
        ge=1e-9,
        le=1e6,
        description="the nominal closed loop must end this close to the goal (m)",
    )
    goal_tolerance_deg: FiniteFloat = Field(
        default=0.1, ge=1e-9, le=180, description="... and within this attitude error (deg)"
    )
    disturbances: bool = Field(
        default=True,
        description="also fly the model-error (drag +20 %, added mass -10 %), initial-offset "
        "(0.5 m sideways, 5 deg of yaw) and current cases, and the uncertainty box's "
        "corners and centre (tracking.uncertainty) with its margin",
    )
    prefer_robust: bool = Field(
        default=True,
        description="kinematic plans and survey legs: a plan that the closed loop flies "
        "only nominally (a model of the uncertainty box ends more than 0.5 m or 5 deg "
        "off, or another disturbed case fails or ends more than 1 m off) gives way to "
        "the next exact plan that holds under every case, its reason naming the faster "
        "plan passed over; where none holds, the plan of the largest margin; false: the "
        "fastest plan flown nominally (its reason still says 'not robust'). No effect "
        "without disturbances",
    )
    include_gains: bool = Field(default=True, description="false leaves tracking.gains empty")
    uncertainty: UncertaintySpec = Field(
        default_factory=lambda: UncertaintySpec(),
        description="the box of models flown with the disturbances (robust: it holds)",
    )


class TrackingOut(StrictModel):
    """The feedback law along the reference ``samples``."""

    error_state: str = Field(default=ERROR_STATE_TEXT, description="the error convention")
    law: str = Field(default=LAW_TEXT, description="the command")
    error_names: list[str] = Field(default_factory=lambda: list(ERROR_NAMES))
    error_units: list[str] = Field(default_factory=lambda: list(ERROR_UNITS))
    units: list[str] | None = Field(
        None,
        description="the unit of each input, in which the feedforward u_r (the samples' "
        "controls), the rows of gains, max_controls, hold_controls and control_scale are "
        "given: physical actuators in their API units (rpm for a propeller, deg for a "
        "fin pair, N for a thruster), so that the law in these units gives exactly the "
        "commands the closed loop flew; null: the actuator set's own units",
    )
    t_s: list[float] = Field(description="gain times (s): gains[k] holds on [t_s[k], t_s[k+1])")
    gains: list[list[list[float]]] = Field(
        description="shape (len(t_s), m, 12): input units (see units: rpm, deg for "
        "physical actuators) per unit of error (m, rad, m/s, rad/s); empty when "
        "include_gains is false"
    )
    max_controls: list[float | None] = Field(
        description="saturation bounds, in the inputs' units (null: none)"
    )
    hold_controls: list[float] = Field(
        description="feedforward after the last sample, in the inputs' units: the controls "
        "that hold the vehicle at rest at the last pose, or, for a reference ending in "
        "motion (a refinement ending on a straight-run trim), those of that steady run"
    )
    current_ned: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        min_length=3,
        max_length=3,
        description="the current (m/s, NED) the plan was made in: after the last sample "
        "the reference drifts with it over the ground (at rest in the water); zero for "
        "kinematic plans, which are made in still water",
    )
    weights: TrackingWeightsSpec
    control_scale: list[float] = Field(
        description="the control tolerances of R, in the inputs' units"
    )


class ClosedLoopCaseOut(StrictModel):
    """One closed-loop flight of the reference with its feedback (CVODES, full dynamics)."""

    name: str = Field(
        description="nominal, model_error, initial_offset, current, or a model of the "
        "uncertainty box: box_drag_<scale>_inertia_<scale> (its corners, then its centre)"
    )
    success: bool = Field(description="false: the simulation failed (message says why)")
    message: str
    final_position_error_m: float | None = Field(
        description="distance from the goal (m) after the settling time (2 s past the "
        "reference's end, holding its last sample and gain)"
    )
    final_attitude_error_rad: float | None
    end_position_error_m: float | None = Field(
        description="distance from the goal (m) at the reference's end"
    )
    max_deviation_m: float | None = Field(description="largest distance from the reference (m)")
    peak_control_fraction: float | None = Field(
        description="largest |u_a| / max_controls_a (null when no input is bounded)"
    )
    saturated_fraction: float | None = Field(description="fraction of the time clipped")
    peak_rate_fraction: float | None = Field(
        None,
        description="largest command rate between samples over the input's rate limit "
        "(null: no rate limit); the closed loop does not enforce rate limits, above 1 the "
        "law asks for faster fins than the limit allows",
    )


class MarginOut(StrictModel):
    """How far the uncertainty box holds: the requested box shrunk or grown about the
    nominal model by ``fraction`` (at most 2), every corner of which was flown and
    ended within 0.5 m and 5 deg of the goal 2 s after the reference."""

    fraction: float = Field(description="of the requested box (1: it holds just so)")
    drag_scale: list[float]
    inertia_scale: list[float]
    added_mass_scale: list[float] | None = None
    at_limit: bool = Field(description="the search stopped at twice the box: at least this")
    limiting_case: str | None = Field(
        None, description="the corner that failed just beyond the margin (null at the limit)"
    )
    flights: int = Field(description="closed-loop flights the search took beyond the cases")


class ClosedLoopOut(StrictModel):
    """The closed-loop verification: the nominal case decides ``flown``."""

    flown: bool
    reason: str
    goal_tolerance_m: float
    goal_tolerance_rad: float
    open_loop_growth_per_s: float = Field(
        description="largest real eigenvalue of the open-loop error dynamics along the "
        "reference (1/s); above zero it is open-loop unstable and needs the feedback"
    )
    uncontrolled_dimension: int = Field(
        description="directions of the error state no input reaches (no feedback there)"
    )
    uncontrolled_growth_per_s: float = Field(
        description="their largest growth rate (1/s): above zero only the model's symmetry "
        "keeps the vehicle on the reference there (a planar torpedo pitching at speed)"
    )
    robust: bool | None = Field(
        None,
        description="whether the uncertainty box holds (its corners and centre end within "
        "0.5 m and 5 deg of the goal 2 s after the reference) and every other disturbed "
        "case flew and ended within 1 m (null: none was flown); flown decides the status",
    )
    margin: MarginOut | None = Field(
        None, description="how far the box holds (null: not searched, or not flown)"
    )
    cases: list[ClosedLoopCaseOut]
    nominal_position: list[list[float]] = Field(
        default_factory=list,
        description="the nominal flight's NED positions (m) at the sample times",
    )
    design_s: float
    simulation_s: float
    margin_s: float = Field(0.0, description="the margin's search (s)")


def finite_or_none(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)
