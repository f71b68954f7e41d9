"""``POST /v1/replans``: a plan from where the vehicle is (moving, its commands in effect)
with the actuator set as it now is (docs/replanning.md).

Units SI; body velocities ``(u, v, w, p, q, r)`` (m/s, rad/s); commands in the set's API
units (rpm, degrees in Prestero's sign: a positive rudder turns to port); positions NED
(m).  The answer is a plan's (``POST /v1/plans``) with the crippled set's ``analysis``,
the ``alternatives`` where the goal cannot be reached, and for the reduced models the
``stop`` that brings the vehicle to rest first.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field

from service.schemas.common import StrictModel, Vector3, Vector6
from service.schemas.plans import MovingStartSpec, PlanRequest, PlanResponse

_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100",
    "actuators": {"preset": "remus100-rudder-jammed", "parameters": {"rudder_jammed_deg": 5}},
    "start": {
        "position": [0.0, 0.0, 10.0],
        "euler_deg": [-3.84, -4.04, 0.0],
        "velocity": [1.1931, 0.0054, -0.0842, 0.0, 0.0, 0.0],
        "commands": [1250.0, -13.22],
    },
    "goal": {"position": [200.0, 50.0, 10.0]},
}


class ReplanRequest(PlanRequest):
    """A plan request from a moving start.  ``goal`` without ``quaternion`` and
    ``euler_deg`` leaves its heading free (physical sets: the fastest word over eight
    headings; the reduced models plan to the identity attitude)."""

    start: MovingStartSpec

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [_EXAMPLE]})


class AlternativeOut(StrictModel):
    kind: Literal["loiter", "nearest", "surface"] = Field(
        description="loiter: the circle the vehicle can hold (flown in closed loop: the "
        "answer's samples); nearest: the reachable point nearest the goal; surface: the "
        "propeller stopped, the positively buoyant vehicle rises"
    )
    description: str
    position: Vector3 | None = Field(
        None, description="NED (m): the circle's centre, the point, or none"
    )
    radius_m: float | None = None
    turn_rate_deg_s: float | None = Field(None, description="about NED down, + to starboard")
    depth_rate_mps: float | None = Field(None, description="NED down (m/s): negative rises")
    duration_s: float | None = Field(None, description="a lap, the time to get there, or up")
    flown: bool | None = Field(None, description="its nominal closed loop reached it")


class TrimOut(StrictModel):
    name: str
    turn_rate_deg_s: float = Field(description="about NED down, + to starboard")
    radius_m: float | None
    depth_rate_mps: float = Field(description="NED down (m/s)")
    commands: list[float] = Field(description="the set's commands (rpm, deg)")


class CrippledOut(StrictModel):
    failures: list[str] = Field(description="what is jammed or missing")
    lost: list[str] = Field(description="the motions lost")
    remaining: list[str] = Field(description="the motions that remain, in words")
    trims: list[TrimOut] = Field(description="the remaining trims measured")
    radius_against_rpm: dict[str, float] = Field(
        default_factory=dict, description="rpm to the level turn's radius (m)"
    )
    reachable: str = Field(description="which goals remain reachable")


class StopOut(StrictModel):
    """The reduced models' first segment: to rest along the decoupled motion the start is
    on, ``xi(t) = speed (1 - t/T)^2 field``; its controls ascending powers of t."""

    field: Vector6 = Field(description="the decoupling field V (unit norm, body velocity)")
    speed: float = Field(description="|xi_0|: the start's speed along it")
    duration_s: float
    extent: float = Field(description="s(T) = speed T / 3: the stop is exp(extent V)")
    coefficients: list[list[float]] = Field(description="per input, ascending powers of t")
    binding_limit: str
    decoupling_residual: float
    end: list[float] = Field(description="NED position (m) where it comes to rest")


class ReplanResponse(PlanResponse):
    status: Literal["planned", "unreachable", "unflyable"] = Field(
        description="planned: flown in nominal closed loop from the given state to the goal; "
        "unreachable: the set as it now is cannot reach the goal (reason, analysis and "
        "alternatives say what remains; for a jammed rudder the samples are the loiter "
        "alternative's flight); unflyable: reached, but the closed loop misses it"
    )
    analysis: CrippledOut | None = Field(None, description="what the crippled set still does")
    alternatives: list[AlternativeOut] = Field(default_factory=list)
    stop: StopOut | None = Field(None, description="reduced models: the segment to rest")
    start_decoupling_residual: float | None = Field(
        None, description="reduced models: the start velocity's relative decoupling residual"
    )
    heading_free: bool = Field(False, description="the goal gave no attitude")
