"""Schemas of kinematic motion plans (``POST /v1/plans``, ``auvplan plan``).

Units SI; body-velocity 6-vectors ``(u, v, w, p, q, r)`` (m/s, rad/s); positions NED
(m); quaternions ``(w, x, y, z)`` body to NED; Euler angles ZYX ``(roll, pitch,
yaw)`` in degrees.  Control polynomial coefficients are ascending powers of the
local time ``t - t_start_s`` of their segment, in the actuators' units.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field

from service.schemas.common import (
    Current3,
    FiniteFloat,
    JsonInt,
    PoseSpec,
    RateLimit,
    RequestModel,
    SampleStep,
    SpeedLimit,
    StrictModel,
    Vector3,
    Vector6,
)
from service.schemas.decoupling import DecouplingRequest
from service.schemas.tracking import ClosedLoopOut, TrackingOut, TrackingSpec

Profile = Literal["cubic", "quintic"]

_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100-paper",
    "actuators": {"preset": "torpedo-surge-rudder"},
    "fluid": "viscous",
    "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
    "goal": {"position": [20.0, 10.0, 10.0], "euler_deg": [0, 0, 180]},
    "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    "profile": "cubic",
}


class LimitsSpec(RequestModel):
    """Kinematic limits; control bounds come from the actuators' ``max_controls``."""

    max_speed_mps: SpeedLimit = Field(description="bound on |nu| (m/s)")
    max_angular_rate_radps: RateLimit = Field(description="bound on |Omega| (rad/s)")


class PlanFields(DecouplingRequest):
    """A decoupling request plus the start, the goal, the limits and the sampling (what
    plans and refinements share)."""

    start: PoseSpec
    goal: PoseSpec
    profile: Profile = Field("cubic", description="rest-to-rest time scaling of each segment")
    sample_dt_s: SampleStep | None = Field(
        None, description="step of the sampled trajectory (s); default 1/200 of the plan"
    )
    segment_budget: JsonInt = Field(6, ge=1, le=8, description="most kinematic motions in a plan")
    current_ned_mps: Current3 = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="constant current (m/s, NED): kinematic motions are exact in still water, "
        "so the closed loop is also flown in this current (the 'current' case)",
    )
    seed: JsonInt = Field(0, ge=0, description="seed of the multi-start search (deterministic)")
    tracking: TrackingSpec = Field(
        default_factory=lambda: TrackingSpec(),
        description="the feedback's weights, the goal tolerance of the closed loop, which "
        "cases to fly, and whether the response carries the gains",
    )

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [_EXAMPLE]})


# what a physical actuator set's plans and surveys take instead of kinematic limits
OptionalLimits = Annotated[
    LimitsSpec | None,
    Field(
        description="kinematic limits: required for the reduced models' kinematic plans and "
        "surveys; not used by a physical actuator set, whose speed and turns are its trims'"
    ),
]
CruiseRpm = Annotated[
    float | None,
    Field(
        gt=0,
        le=100000,
        allow_inf_nan=False,
        description="physical actuators only: the propeller speed of every trim (rpm); default "
        "1250, a level run whose commands keep the control margin",
    ),
]
ControlMargin = Annotated[
    float,
    Field(
        ge=0,
        le=0.9,
        allow_inf_nan=False,
        description="physical actuators only: the share of each command's bound the trims and "
        "maneuvers leave to the feedback (as refine.control_margin)",
    ),
]


class MovingStartSpec(PoseSpec):
    """Where the vehicle is: its pose, and (optionally) its body velocity and the commands
    in effect."""

    velocity: Vector6 | None = Field(
        None,
        description="body velocity (u, v, w, p, q, r) in m/s and rad/s, body frame; absent: "
        "on the cruise trim (physical sets) or at rest (reduced models)",
    )
    commands: list[FiniteFloat] | None = Field(
        None,
        max_length=16,
        description="physical sets only: the commands in effect, one per command of the set "
        "in its order (rpm, then degrees in Prestero's sign: a positive rudder turns to "
        "port); a jammed fin is no command; absent: the trim's",
    )

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        json_schema_extra={
            "examples": [
                {
                    "position": [0.0, 0.0, 10.0],
                    "euler_deg": [-3.84, -4.04, 0.0],
                    "velocity": [1.1931, 0.0054, -0.0842, 0.0, 0.0, 0.0],
                    "commands": [1250.0, -1.02, -13.22],
                }
            ],
            "anyOf": [
                {"properties": {"quaternion": {"type": "null"}}},
                {"properties": {"euler_deg": {"type": "null"}}},
            ],
        },
    )


class PlanRequest(PlanFields):
    """A plan request: kinematic motions for the reduced models' actuator sets (with
    ``limits``), trims and maneuvers for physical ones (``cruise_rpm``,
    ``control_margin``)."""

    start: MovingStartSpec
    limits: OptionalLimits = None
    cruise_rpm: CruiseRpm = None
    control_margin: ControlMargin = 0.1

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [_EXAMPLE]})


class SegmentOut(StrictModel):
    """One kinematic motion ``g(t) = g_begin exp(s(t) extent field)``."""

    kind: Literal["kinematic"] = "kinematic"
    field: Vector6 = Field(description="decoupling field V, unit norm, body velocity")
    extent: float = Field(description="L >= 0: the segment is exp(L V)")
    duration_s: float
    t_start_s: float
    profile: Profile
    coefficients: list[list[float]] = Field(
        description="per input: ascending powers of (t - t_start_s), actuator units; the "
        "paper's controls, without the restoring forces' compensation that samples.controls "
        "add for a vehicle with C_G not at C_B"
    )
    family_index: int
    family_kind: Literal["subspace", "ray", "cone"]
    binding_limit: str = Field(description="the limit that sets the duration")
    decoupling_residual: float = Field(description="relative part of nabla~_V V outside span Y")
    description: str
    unusual: bool = Field(description="surge in reverse, or turning without surge")


class PhysicalSegmentOut(StrictModel):
    """One part of a physical vehicle's plan (``docs/remus100.md``, *Plans*): a trim held
    (``kind: trim``: constant body velocity and commands, the pose on a line, circle or
    helix) or a maneuver between two trims (``kind: maneuver``, solved once by the OCP and
    placed here by symmetry)."""

    kind: Literal["trim", "maneuver"]
    name: str = Field(
        description="the trim (straight, port, gentle starboard, dive, ...) or the maneuver "
        "(straight to port, ...)"
    )
    t_start_s: float
    t_end_s: float
    duration_s: float
    start_position: Vector3 = Field(description="NED (m) where the segment starts")
    start_heading_deg: float = Field(description="heading where it starts (deg from north)")
    turn_rate_deg_s: float | None = Field(
        default=None, description="trim: about NED down (deg/s, positive to starboard)"
    )
    depth_rate_mps: float | None = Field(
        default=None, description="trim: NED down (m/s, positive down)"
    )
    radius_m: float | None = Field(
        default=None, description="trim: the turn's radius (m); null if straight"
    )
    commands: list[float] = Field(
        description="trim: its constant commands; maneuver: its first; in the units of "
        "input_units (rpm, deg)"
    )


PlanSegment = Annotated[SegmentOut | PhysicalSegmentOut, Field(discriminator="kind")]


class SamplesOut(StrictModel):
    """The planned trajectory, one row per sample in each list."""

    t_s: list[float]
    position: list[Vector3]
    quaternion: list[list[float]] = Field(description="(w, x, y, z), body to NED")
    velocity: list[Vector6] = Field(description="body velocity (m/s, rad/s)")
    controls: list[list[float]] = Field(
        description="the feedforward, one value per input (actuator units): the segments' "
        "polynomial controls plus, for a vehicle with restoring forces (C_G not at C_B), "
        "the controls that balance them at the planned attitude"
    )


class VerificationOut(StrictModel):
    """The plan flown on the full forced dynamics: in closed loop with its feedback
    (``closed_loop``, which decides the status) and, for information, the open-loop
    replay of the feedforward controls (the other fields: an open-loop unstable motion
    drifts off without feedback however exact it is)."""

    final_position_error_m: float | None = Field(description="open-loop replay: end error (m)")
    final_attitude_error_rad: float | None
    max_deviation_m: float | None = Field(
        description="open-loop replay: largest distance between simulated and planned "
        "positions (m), at 64 points a segment for plans, at the grid points for refinements"
    )
    final_speed_mps: float | None
    closed_loop: ClosedLoopOut | None = None


class PoseOut(StrictModel):
    position: Vector3
    quaternion: list[float] = Field(description="(w, x, y, z)")
    euler_deg: Vector3 = Field(description="ZYX (roll, pitch, yaw) in degrees")


class PlanResponse(StrictModel):
    status: Literal["planned", "unreachable", "unflyable"] = Field(
        description="planned: exact and flown in nominal closed loop to the goal tolerance; "
        "unreachable: no sequence of kinematic motions reaches the goal; unflyable: exact, "
        "but even the closed loop cannot fly it (reason says why)"
    )
    reason: str
    input_names: list[str]
    input_fields: list[Vector6] = Field(
        description="one body-velocity 6-vector per input; empty for physical actuators, whose "
        "force depends on the state"
    )
    input_units: list[str] | None = Field(
        default=None, description="physical actuators: the units of samples.controls, segments' "
        "commands and tracking (rpm, deg)"
    )
    segments: list[PlanSegment] = Field(
        description="kinematic motions (kind: kinematic) or, for physical actuators, trims and "
        "maneuvers (kind: trim, maneuver)"
    )
    word: str | None = Field(
        default=None,
        description="physical actuators: the plan's word of trims and maneuvers (port S "
        "gentle starboard, ...)",
    )
    samples: SamplesOut = Field(description="the reference the tracking feedback holds")
    tracking: TrackingOut | None = Field(None, description="the feedback law along samples")
    verification: VerificationOut | None
    total_duration_s: float
    sample_dt_s: float
    composition_error_m: float = Field(description="position error of the kinematic composition")
    composition_error_rad: float
    unreachable_directions: list[str] = Field(
        default_factory=list, description="what cannot change (body frame at the start)"
    )
    missing_directions: list[Vector6] = Field(
        default_factory=list, description="directions of se(3) the fields' Lie algebra leaves out"
    )
    closest: PoseOut | None = Field(None, description="closest configuration reached")
    elapsed_s: float
