"""Schemas of routes through waypoints (``POST /v1/missions/route``).

Positions NED (m; the third coordinate the depth, positive down), latitude and
longitude in degrees on WGS 84, headings in degrees from north towards east, times s.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field, model_validator

from service.schemas.common import (
    MAX_DISTANCE_M,
    AngleDeg,
    FiniteFloat,
    JsonInt,
    Position3,
    RequestModel,
    StrictModel,
    Vector3,
)
from service.schemas.decoupling import DecouplingRequest
from service.schemas.plans import (
    ControlMargin,
    CruiseRpm,
    OptionalLimits,
    PlanSegment,
    PoseOut,
    Profile,
    SamplesOut,
    VerificationOut,
)
from service.schemas.survey import GeoPoint
from service.schemas.tracking import TrackingOut, TrackingSpec

# a route's legs are planned one after another in one synchronous solve: a physical leg
# takes 0.1 to 0.3 s warm (its word search and its closed-loop flights), a reduced
# model's up to a second, so 100 waypoints stay within the synchronous time limit
MAX_ROUTE_WAYPOINTS = 100

_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100",
    "actuators": {"preset": "remus100-fins"},
    "fluid": "viscous",
    "origin": {"latitude_deg": 41.52, "longitude_deg": -70.672},
    "waypoints": [
        {"position": [0.0, 0.0, 10.0]},
        {"position": [90.0, 30.0, 10.0]},
        {"latitude_deg": 41.52144, "longitude_deg": -70.67224, "depth_m": 12.0},
        {"position": [230.0, 20.0, 12.0], "heading_deg": 0.0},
    ],
}


class WaypointSpec(RequestModel):
    """A waypoint: ``position`` (m, local NED at the route's ``origin``; the third
    coordinate the depth below the surface, at least 0), or ``latitude_deg``,
    ``longitude_deg`` and ``depth_m`` (the surveys' geodetic conventions); optionally the
    ``heading_deg`` to pass it with (default: chosen, along the bisector of the legs)."""

    position: Position3 | None = Field(
        None, description="local NED (m) at the route's origin; z is the depth (>= 0)"
    )
    latitude_deg: FiniteFloat | None = Field(None, gt=-90, lt=90)
    longitude_deg: FiniteFloat | None = Field(None, ge=-180, le=180)
    depth_m: FiniteFloat | None = Field(
        None, ge=0, le=MAX_DISTANCE_M, description="below the sea surface (m)"
    )
    heading_deg: AngleDeg | None = Field(
        None,
        description="the heading (yaw) to pass the waypoint with, deg from north towards "
        "east; default: the bisector of the incoming and outgoing legs (docs/routes.md)",
    )

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "oneOf": [
                {
                    "required": ["position"],
                    "properties": {
                        "position": {"not": {"type": "null"}},
                        "latitude_deg": {"type": "null"},
                        "longitude_deg": {"type": "null"},
                        "depth_m": {"type": "null"},
                    },
                },
                {
                    "required": ["latitude_deg", "longitude_deg", "depth_m"],
                    "properties": {
                        "position": {"type": "null"},
                        "latitude_deg": {"not": {"type": "null"}},
                        "longitude_deg": {"not": {"type": "null"}},
                        "depth_m": {"not": {"type": "null"}},
                    },
                },
            ]
        },
    )

    @model_validator(mode="after")
    def _one_form(self) -> WaypointSpec:
        geodetic = (self.latitude_deg, self.longitude_deg, self.depth_m)
        if self.position is not None:
            if any(v is not None for v in geodetic):
                raise ValueError(
                    "give position, or latitude_deg, longitude_deg and depth_m, not both"
                )
        elif any(v is None for v in geodetic):
            raise ValueError("give position, or latitude_deg, longitude_deg and depth_m")
        return self


class RouteRequest(DecouplingRequest):
    """A route through ``waypoints`` (at least 2, at most
    :data:`MAX_ROUTE_WAYPOINTS`) on a vehicle and actuator set: a physical set at its
    cruise (``cruise_rpm``, ``control_margin``), a reduced model within ``limits``."""

    waypoints: list[WaypointSpec] = Field(min_length=2, max_length=MAX_ROUTE_WAYPOINTS)
    origin: GeoPoint | None = Field(
        None,
        description="the geodetic origin of the local positions; default: the first "
        "waypoint where every waypoint is in latitude and longitude; required where the "
        "two forms are mixed; without it a local route's files need "
        "?latitude_deg=&longitude_deg=",
    )
    limits: OptionalLimits = None
    cruise_rpm: CruiseRpm = None
    control_margin: ControlMargin = 0.1
    profile: Profile = "cubic"
    turn_segment_budget: JsonInt = Field(6, ge=1, le=8)
    current_ned_mps: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    tracking: TrackingSpec = Field(
        default_factory=lambda: TrackingSpec(include_gains=False),
        description="every leg is flown in closed loop with its feedback; include_gains adds "
        "each leg's samples and gains to the response",
    )

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [_EXAMPLE]})


class RouteWaypointOut(StrictModel):
    """A waypoint as the route passes it."""

    position: Vector3 = Field(description="local NED (m)")
    latitude_deg: float | None = Field(None, description="with a geodetic origin")
    longitude_deg: float | None = None
    heading_deg: float = Field(description="the heading (yaw) it is passed with (deg)")
    heading_given: bool = Field(description="given in the request, or chosen")


class RouteLegOut(StrictModel):
    """The leg from waypoint ``index`` to waypoint ``index + 1``."""

    index: int
    status: Literal["planned", "unreachable", "unflyable"]
    reason: str
    needs_refinement: bool = Field(description="no plan, or one the closed loop cannot fly")
    loops: bool = Field(
        description="the leg flies past its goal waypoint and rejoins it (too close for the "
        "turn at the headings): the note says how far it turns"
    )
    note: str
    word: str | None = Field(None, description="physical sets: the word of trims and maneuvers")
    t_start_s: float = Field(description="start of the leg in the route (s)")
    duration_s: float
    start: PoseOut
    goal: PoseOut
    segments: list[PlanSegment] = Field(
        description="segment times from the leg's start: kinematic motions, or a physical "
        "vehicle's trims and maneuvers"
    )
    verification: VerificationOut | None
    samples: SamplesOut | None = Field(
        None, description="the leg's reference (times from its start), with include_gains"
    )
    tracking: TrackingOut | None = Field(None, description="the leg's feedback, with include_gains")


class RouteResponse(StrictModel):
    fluid: Literal["ideal", "viscous"]
    origin: GeoPoint | None = Field(
        None, description="geodetic origin of the positions (given, or the first waypoint)"
    )
    input_names: list[str]
    input_units: list[str] = Field(description="units of the commands (rpm, deg, or SI)")
    waypoints: list[RouteWaypointOut]
    legs: list[RouteLegOut]
    total_duration_s: float = Field(description="sum of the legs (s)")
    needs_refinement: list[int] = Field(description="indices of legs not planned or not flown")
    planned: bool = Field(description="every leg planned and flown in closed loop")
    looping: list[int] = Field(description="legs that fly past their goal waypoint and rejoin it")
    not_robust: list[int] = Field(
        default_factory=list,
        description="legs flown only nominally: a disturbed case fails or ends more than 1 m off",
    )
    notes: list[str]
    elapsed_s: float
