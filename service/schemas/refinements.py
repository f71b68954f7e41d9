"""Schemas of the OCP refinement (``auvplan refine``; the HTTP job API runs the same).

A refine request is a plan request (vehicle, actuators, fluid, start, goal, limits,
profile, sample_dt_s, current) plus ``refine`` options.  Units SI; positions NED (m);
quaternions ``(w, x, y, z)`` body to NED; body velocities ``(u, v, w, p, q, r)``
(m/s, rad/s); controls in the actuators' units.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Discriminator, Field, Tag

from service.schemas.common import (
    Current3,
    Distance,
    FiniteFloat,
    JsonInt,
    PositivePhysical,
    RequestModel,
    StrictModel,
)
from service.schemas.plans import LimitsSpec, PlanFields, SamplesOut, VerificationOut
from service.schemas.tracking import TrackingOut

_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100-paper",
    "actuators": {"preset": "torpedo-surge-rudder", "max_controls": [20.0, 10.0]},
    "fluid": "viscous",
    "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
    "goal": {"position": [0.0, 10.0, 10.0], "euler_deg": [0, 0, 180]},
    "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    "sample_dt_s": 0.5,
    "refine": {"intervals": 40, "objective": "energy", "horizon_s": 40.0, "warm_start": "none"},
}


# A horizon of at least 1 ms (s); the most is the service's max_horizon_s (a limit problem).
Horizon = Annotated[float, Field(allow_inf_nan=False, ge=1e-3)]
HorizonSpec = Annotated[
    Annotated[Horizon, Tag("HorizonFixed")]
    | Annotated[Annotated[list[Horizon], Field(min_length=2, max_length=2)], Tag("HorizonRange")],
    Discriminator(lambda v: "HorizonRange" if isinstance(v, list) else "HorizonFixed"),
]


class RefineSolveSpec(RequestModel):
    """How to solve one refinement: transcription size, objective, solver, horizon,
    limits of the work (shared by refinements and a survey's refined turn-arounds)."""

    intervals: JsonInt = Field(50, ge=2, le=400, description="N collocation intervals")
    degree: JsonInt = Field(3, ge=1, le=7, description="collocation polynomial degree")
    scheme: Literal["radau", "legendre"] = "radau"
    objective: Literal["energy", "time", "weighted"] = Field(
        "energy",
        description="energy: integral of sum (sigma_a / bound_a)^2 dt (physical actuators: "
        "the propellers' shaft energy 2 pi n Q over the nominal shaft power, plus 0.01 "
        "sum (delta / delta_max)^2 for the fins); time: T; weighted: time_weight * T + energy",
    )
    time_weight: FiniteFloat = Field(
        1.0, ge=0, le=1e6, description="weight of T in 'weighted' (1/s)"
    )
    solver: Literal["ipopt", "fatrop"] = Field(
        "ipopt",
        description="'ipopt' (MUMPS; proves infeasibility; stops at max_cpu_s with its last "
        "iterate) or 'fatrop' (stage-wise; faster on most problems, but it reports an "
        "infeasible problem as 'failed', and having no time limit of its own it is stopped "
        "from outside past max_cpu_s: the job fails with a time-limit problem, no iterate)",
    )
    horizon_s: HorizonSpec | None = Field(
        None,
        description="fixed duration T (s), or [min, max] (min <= max) for a free horizon; "
        "default: the kinematic plan's duration (fixed for 'energy', free within [0.2, 2] times it "
        "otherwise), or an estimate from distance and speed limit",
    )
    max_cpu_s: FiniteFloat = Field(
        30.0,
        gt=0,
        le=600,
        description="CPU-time limit (s) of each solve ('best' runs two, and an IPOPT solve "
        "that stalls or fails is repeated with the adaptive barrier update, then with "
        "another MUMPS scaling): IPOPT's own "
        "max_cpu_time; for FATROP, which has none, the kernel stops the solver process once "
        "the solve has used it (rounded up to whole seconds); the job's own wall-clock limit "
        "applies to all",
    )
    max_iterations: JsonInt = Field(500, ge=1, le=10000)
    tolerance: FiniteFloat = Field(1e-6, gt=0, lt=1)
    control_margin: FiniteFloat = Field(
        0.1,
        ge=0,
        le=0.9,
        description="the share of each actuator bound kept for the tracking feedback: the "
        "refined controls keep to (1 - control_margin) max_controls, and the closed loop "
        "clips at max_controls; an optimum rides its bounds, and a reference at a bound "
        "leaves the feedback nothing on that side (0: the whole bound for the plan)",
    )

    def relation_problem(self) -> tuple[str, str] | None:
        """``(field, reason)`` of a relation between values that JSON Schema cannot state
        (``service.usecases.convert.check_refine_options`` answers it as a domain error)."""
        if isinstance(self.horizon_s, list) and self.horizon_s[0] > self.horizon_s[1]:
            return "refine.horizon_s", "need min <= max"
        return None


class RefineOptionsSpec(RefineSolveSpec):
    """How to refine: transcription size, objective, solver, horizon, current."""

    current_mps: Current3 | None = Field(
        None, description="constant current (m/s, NED); default the request's current_ned_mps"
    )
    depth_band_m: list[Distance] | None = Field(
        None,
        min_length=2,
        max_length=2,
        description="[z_min, z_max] NED depth bounds (m), z_min <= z_max",
    )
    max_control_rates: list[PositivePhysical] | None = Field(
        None,
        description="|d sigma_a / dt| bounds, one per input (units per s; rpm/s and deg/s "
        "for physical actuators, whose own rate limits apply otherwise)",
    )
    trim_rpm: FiniteFloat | None = Field(
        None,
        gt=0,
        le=5000,
        description="physical actuators: start and goal on the level straight-run trim at "
        "this propeller speed, flying forward (positions and headings from the poses; roll, "
        "pitch, speeds from the trim). A fin-steered vehicle has no rest-to-rest turn",
    )
    warm_start: Literal["best", "plan", "none"] = Field(
        "best",
        description="'best' (default): solve from the kinematic plan (when one exists) and "
        "from the straight line, and keep the better (solved first, then the lower "
        "objective; about twice the time of one solve). 'plan': from the kinematic plan "
        "only; 'none': from the straight line (slerped attitude) only. The OCP is "
        "non-convex: a plan that turns in reverse can lead to a worse local optimum. "
        "Physical actuators have no kinematic plan: rest to rest, the plan is the reduced "
        "model's (docs/remus100.md) with the nominal commands; the first note says which",
    )

    def relation_problem(self) -> tuple[str, str] | None:
        """``(field, reason)`` of a relation between values that JSON Schema cannot state
        (``service.usecases.convert.check_refine_options`` answers it as a domain error)."""
        problem = super().relation_problem()
        if problem is not None:
            return problem
        if self.depth_band_m is not None and self.depth_band_m[0] > self.depth_band_m[1]:
            return "refine.depth_band_m", "need z_min <= z_max"
        return None


class RefineRequest(PlanFields):
    """A plan request plus refinement options.  ``limits.max_speed_mps`` bounds the
    speed through the water along the refined motion; the control bounds are the
    actuators' ``max_controls``."""

    limits: LimitsSpec
    refine: RefineOptionsSpec = Field(default_factory=lambda: RefineOptionsSpec.model_validate({}))

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [_EXAMPLE]})


class CommandsOut(StrictModel):
    """Physical actuators' commands on the grid, in API units (rpm, deg, N): the
    commanded values and the effective ones (equal: no actuator lag is published)."""

    units: list[str]
    t_s: list[float]
    commanded: list[list[float]]
    effective: list[list[float]]


class CollocationErrorOut(StrictModel):
    """The collocation's own error over one interval: the full dynamics integrated from
    the collocated state at the interval's start with its controls, against the
    collocated state at its end; the largest over the intervals.  Nothing compounds
    (each interval starts on the collocation), so this is how well the grid resolves
    the motion; the feedback holds the collocated trajectory and cannot remove it."""

    position_m: float | None = Field(description="largest position error (m); null: not computed")
    attitude_rad: float | None = Field(description="largest attitude error (rad)")
    interval: int = Field(description="the interval of the largest position error (0-based)")
    at_s: float = Field(description="its start time (s)")


class RefineResponse(StrictModel):
    """What the refinement produced (see ``ocp.solution.RefinementResult``)."""

    status: Literal["solved", "infeasible", "iteration_limit", "time_limit", "failed"]
    solver_status: str = Field(description="the solver's own return status")
    solver: Literal["ipopt", "fatrop"]
    solver_options: dict[str, Any]
    objective: float
    iterations: int
    build_time_s: float = Field(description="0 when the NLP came from the cache")
    solve_time_s: float
    cache_hit: bool
    max_violation: float = Field(description="largest constraint violation of the NLP")
    horizon_s: float
    intervals: int
    degree: int
    scheme: str
    warm_started: bool
    input_names: list[str]
    input_units: list[str] = Field(
        description="the unit of each input's controls in samples, grid and tracking: "
        "rpm for a propeller, deg for a fin pair, N for a thruster of a physical set; the "
        "actuator set's own units otherwise"
    )
    samples: SamplesOut = Field(
        description="dense trajectory, the reference the tracking feedback holds (controls "
        "piecewise constant, sampled; in input_units)"
    )
    grid: SamplesOut = Field(description="the N + 1 grid points (controls in input_units)")
    tracking: TrackingOut | None = Field(
        None, description="the feedback law along samples (null when the solve has no point)"
    )
    verification: VerificationOut | None = Field(
        description="the closed-loop flights of samples with tracking, and the open-loop "
        "simulation of the piecewise-constant controls against the goal"
    )
    max_quaternion_norm_error: float
    collocation_error: CollocationErrorOut | None = Field(
        None,
        description="the collocation's error over one interval (null when the solve has no "
        "point to check)",
    )
    commands: CommandsOut | None = Field(
        None, description="physical actuators: the grid's commands in rpm and degrees"
    )
    notes: list[str] = Field(default_factory=list)
    elapsed_s: float
