"""Schemas of trims (``POST /v1/trims``) and of a vehicle's envelope
(``GET /v1/vehicles/{name}/envelope``).

A trim is a relative equilibrium of the full model (``models.trims``): constant body
velocity and commands, the attitude turning about the vertical at a constant rate, the
position on a line, circle or helix.  Units: velocities m/s and rad/s (body frame,
``(u, v, w, p, q, r)``); angles and fins in degrees; the propeller in rpm; turn rates
in deg/s about NED down (positive to starboard); depth rates in m/s (positive down).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field

from service.schemas.common import (
    ActuatorSpec,
    Fluid,
    RequestModel,
    StrictModel,
    VehicleSpec,
)

_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100",
    "actuators": {"preset": "remus100-fins"},
    "fluid": "viscous",
    "rpm": 1250,
    "turn_rate_deg_s": 3.0,
    "depth_rate_mps": 0.2,
}

Rpm = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1e5)]
TurnRate = Annotated[float, Field(allow_inf_nan=False, ge=-360.0, le=360.0)]
FinAngle = Annotated[float, Field(allow_inf_nan=False, ge=-90.0, le=90.0)]
DepthRate = Annotated[float, Field(allow_inf_nan=False, ge=-10.0, le=10.0)]


class TrimRequest(RequestModel):
    """One trim: the propeller's rpm, the turn (its rate or the rudder) and the depth
    rate.  Neither ``turn_rate_deg_s`` nor ``rudder_deg``: a straight run (a set
    without a rudder turns where its trim does); both: refused (422 naming
    ``rudder_deg``).  No ``depth_rate_mps``: level (a set whose stern planes are jammed
    or removed climbs or dives where its trim does)."""

    vehicle: VehicleSpec = "remus100"
    actuators: ActuatorSpec
    fluid: Fluid = Field("viscous", description="'viscous' only: an ideal fluid has no trim")
    rpm: Rpm = Field(description="the propeller's speed (rpm), held; within its max_rpm")
    turn_rate_deg_s: TurnRate | None = Field(
        None, description="the turn rate about NED down (deg/s, positive to starboard)"
    )
    rudder_deg: FinAngle | None = Field(
        None,
        description="the rudder's deflection (deg), held; the turn rate is solved for.  "
        "as every rudder angle of the API: positive turns to starboard (the negative "
        "of Prestero's delta_r)",
    )
    depth_rate_mps: DepthRate | None = Field(
        None,
        description="NED down velocity (m/s, positive down); default 0 (level), or solved "
        "for where the stern planes are jammed or removed",
    )

    model_config = ConfigDict(
        extra="forbid", strict=True, json_schema_extra={"examples": [_EXAMPLE]}
    )


class CommandOut(StrictModel):
    """One command of the trim against its bound (rpm, deg or N)."""

    name: str
    unit: str
    value: float
    bound: float
    margin: float = Field(description="bound - |value| (negative: beyond the bound)")
    margin_fraction: float = Field(description="margin / bound (the share of the bound left)")
    given: bool = Field(description="held by the request (the rpm, a given rudder)")


class TrimResponse(StrictModel):
    """The trim's motion and commands at its start (the origin, heading north)."""

    status: Literal["trimmed", "infeasible"]
    reason: str = Field("", description="why the trim is infeasible (empty when trimmed)")
    velocity: list[float] = Field(description="body velocity (u, v, w, p, q, r) (m/s, rad/s)")
    velocity_ned_mps: list[float] = Field(description="R nu at the start (m/s, NED)")
    euler_deg: list[float] = Field(description="(roll, pitch, heading) at the start (deg)")
    commands: list[CommandOut]
    turn_rate_deg_s: float = Field(description="about NED down (positive to starboard)")
    depth_rate_mps: float = Field(description="positive down")
    radius_m: float | None = Field(description="the horizontal circle's radius (m); null: straight")
    speed_mps: float = Field(description="|nu| through the water (m/s)")
    eigenvalues: list[list[float]] = Field(
        description="[real, imaginary] (1/s) of the linearised (roll, pitch, u, v, w, p, q, "
        "r) dynamics in the frame turning with the trim, largest real part first"
    )
    residual: float = Field(description="the largest equation residual (m/s^2, rad/s^2, m/s)")
    state: list[float] = Field(description="the full 13-state at the start (NED, quaternion)")


class EnvelopePointOut(StrictModel):
    """The trims' range at one rpm under the control margin."""

    rpm: float
    level_speed_mps: float | None = Field(description="the level straight run's speed (m/s)")
    level_status: Literal["trimmed", "infeasible"]
    least_radius_starboard_m: float | None
    least_radius_port_m: float | None
    max_turn_rate_starboard_deg_s: float | None = Field(
        description="the fastest level turn to starboard (deg/s, positive)"
    )
    max_turn_rate_port_deg_s: float | None = Field(
        description="the fastest level turn to port (deg/s, negative)"
    )
    max_dive_rate_mps: float | None = Field(description="steepest straight dive (m/s, down)")
    max_climb_rate_mps: float | None = Field(description="steepest straight climb (m/s, up)")
    note: str = ""


class EnvelopeOut(StrictModel):
    """``GET /v1/vehicles/{name}/envelope``: trims against rpm within ``(1 -
    control_margin)`` of every bound."""

    vehicle: str
    actuators: str
    control_margin: float
    net_buoyancy_n: float | None
    points: list[EnvelopePointOut]


__all__ = [
    "CommandOut",
    "EnvelopeOut",
    "EnvelopePointOut",
    "TrimRequest",
    "TrimResponse",
]
