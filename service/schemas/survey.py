"""Schemas of lawnmower survey missions (``POST /v1/surveys``, ``auvplan survey``).

Lengths in m, angles in degrees at the API, speeds in m/s, positions NED.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field, model_validator

from service.schemas.common import FiniteFloat, StrictModel, Vector3
from service.schemas.decoupling import DecouplingRequest
from service.schemas.plans import (
    LimitsSpec,
    PoseOut,
    Profile,
    SamplesOut,
    SegmentOut,
    VerificationOut,
)
from service.schemas.tracking import TrackingOut, TrackingSpec

_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100-paper",
    "actuators": {"preset": "torpedo-surge-rudder"},
    "fluid": "viscous",
    "area": {
        "origin_ned": [0.0, 0.0, 10.0],
        "heading_deg": 0.0,
        "length_m": 10000.0,
        "width_m": 50.0,
        "lane_spacing_m": 50.0,
    },
    "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
    "average_speed_mps": 1.6,
}


class SurveyAreaSpec(StrictModel):
    """The rectangle: lanes along ``heading_deg`` from ``origin_ned`` (the first lane's
    start, whose depth is the survey depth), stacked across ``width_m`` to ``side``.
    Give ``lane_spacing_m``, or ``swath_width_m`` and ``overlap`` (spacing = swath
    (1 - overlap))."""

    origin_ned: Vector3 = Field(description="start of the first lane (m, NED); z is the depth")
    heading_deg: FiniteFloat = Field(0.0, description="direction of the lanes, from north to east")
    length_m: FiniteFloat = Field(gt=0)
    width_m: FiniteFloat = Field(gt=0)
    lane_spacing_m: FiniteFloat | None = Field(None, gt=0)
    swath_width_m: FiniteFloat | None = Field(None, gt=0)
    overlap: FiniteFloat | None = Field(None, ge=0, lt=1, description="fraction of the swath")
    side: Literal["starboard", "port"] = "starboard"

    @model_validator(mode="after")
    def _one_spacing(self) -> SurveyAreaSpec:
        if self.lane_spacing_m is None and self.swath_width_m is None:
            raise ValueError("give lane_spacing_m, or swath_width_m (and overlap)")
        if self.lane_spacing_m is not None and (
            self.swath_width_m is not None or self.overlap is not None
        ):
            raise ValueError("give lane_spacing_m or swath_width_m and overlap, not both")
        return self


class SurveyRequest(DecouplingRequest):
    """A decoupling request plus the area, the limits and the transect speed."""

    area: SurveyAreaSpec
    limits: LimitsSpec
    profile: Profile = "cubic"
    average_speed_mps: FiniteFloat | None = Field(
        None, ge=1e-3, description="transect duration = length / speed (never below the least)"
    )
    turn_segment_budget: int = Field(6, ge=1, le=8)
    current_ned_mps: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    tracking: TrackingSpec = Field(
        default_factory=lambda: TrackingSpec(include_gains=False),
        description="every leg is flown in closed loop with its feedback; include_gains "
        "(false by default here: a survey has thousands of legs) adds each leg's samples "
        "and gains to the response",
    )

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [_EXAMPLE]})


class SurveyLegOut(StrictModel):
    index: int
    kind: Literal["transect", "turn"]
    status: Literal["planned", "unreachable", "unflyable"]
    reason: str
    needs_refinement: bool = Field(
        description="no exact kinematic plan, or one the closed loop cannot fly: refine with "
        "the OCP"
    )
    note: str
    t_start_s: float = Field(description="start of the leg in the mission (s)")
    duration_s: float
    start: PoseOut
    goal: PoseOut
    segments: list[SegmentOut] = Field(description="segment times are from the leg's start")
    verification: VerificationOut | None
    samples: SamplesOut | None = Field(
        None, description="the leg's reference (times from its start), with include_gains"
    )
    tracking: TrackingOut | None = Field(None, description="the leg's feedback, with include_gains")


class SurveyResponse(StrictModel):
    fluid: Literal["ideal", "viscous"]
    input_names: list[str]
    lane_count: int
    lane_spacing_m: float = Field(description="distance between neighbouring lanes (m)")
    legs: list[SurveyLegOut]
    total_duration_s: float = Field(description="sum of the planned legs (s)")
    needs_refinement: list[int] = Field(description="indices of legs that need the OCP")
    exact: bool
    notes: list[str]
    elapsed_s: float
