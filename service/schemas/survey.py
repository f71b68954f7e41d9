"""Schemas of lawnmower survey missions (``POST /v1/surveys``, ``auvplan survey``).

Lengths in m, angles in degrees at the API, speeds in m/s, positions NED.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field, JsonValue, model_validator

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
from service.schemas.refinements import HorizonSpec, RefineSolveSpec
from service.schemas.tracking import MarginOut, TrackingOut, TrackingSpec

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

# A small area drawn in longitude and latitude (a GeoJSON Feature, as area.geojson holds
# it): 300 m by 220 m off Woods Hole, lanes at 25 m, 10 m run-outs, 10 m deep.
_GEOJSON_EXAMPLE: dict[str, Any] = {
    "vehicle": "remus100-paper",
    "actuators": {"preset": "torpedo-surge-rudder"},
    "fluid": "viscous",
    "area": {
        "geojson": {
            "type": "Feature",
            "properties": {"name": "example"},
            "geometry": {
                "type": "Polygon",
                "coordinates": [
                    [
                        [-70.672, 41.52],
                        [-70.6694, 41.52],
                        [-70.6694, 41.5227],
                        [-70.672, 41.5227],
                        [-70.672, 41.52],
                    ]
                ],
            },
        },
        "lane_spacing_m": 25.0,
        "turn_around_distance_m": 10.0,
        "entry_corner": "south-west",
        "depth_m": 10.0,
    },
    "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
    "average_speed_mps": 1.6,
}


class GeoPoint(RequestModel):
    """A point on WGS 84 (deg)."""

    latitude_deg: FiniteFloat = Field(gt=-90, lt=90)
    longitude_deg: FiniteFloat = Field(ge=-180, le=180)


EntryCorner = Literal["north-west", "north-east", "south-west", "south-east"]

# the forms drawn as a polygon in a tool's file (each alone, beside the lane options)
_DRAWN = ("geojson", "qgc_plan", "kml")

_GEO_ONLY = (
    "geojson",
    "qgc_plan",
    "kml",
    "corner",
    "bearing_deg",
    "origin",
    "lane_angle_deg",
    "entry_corner",
    "depth_m",
    "altitude_m",
    "seafloor_depth_m",
)


# What ``SurveyAreaSpec._one_spacing`` checks, said in the schema (null counts as absent):
# one of the three forms, one way to give the spacing, depth or altitude.
_NULL: dict[str, JsonValue] = {"type": "null"}
_GIVEN: dict[str, JsonValue] = {"not": {"type": "null"}}


def _form(given: list[str], absent: list[str], extra: dict[str, JsonValue] | None = None) -> Any:
    properties: dict[str, JsonValue] = {name: _GIVEN for name in given}
    properties.update({name: _NULL for name in absent})
    properties.update(extra or {})
    return {"required": given, "properties": properties}


_DEPTH_OR_ALTITUDE: dict[str, JsonValue] = {
    "oneOf": [_form(["depth_m"], ["altitude_m"]), _form(["altitude_m"], ["depth_m"])]
}
_DRAWN_FORMS: list[JsonValue] = [
    {
        "allOf": [
            _form(
                [drawn],
                [
                    *(d for d in _DRAWN if d != drawn),
                    "corner",
                    "origin_ned",
                    "length_m",
                    "width_m",
                ],
            ),
            _form([], ["bearing_deg"]),
            _DEPTH_OR_ALTITUDE,
        ]
    }
    for drawn in _DRAWN
]
_AREA_SCHEMA: dict[str, JsonValue] = {
    "allOf": [
        {
            "oneOf": [
                _form(["lane_spacing_m"], ["swath_width_m", "overlap"]),
                _form(["swath_width_m"], ["lane_spacing_m"]),
            ]
        },
        {
            "oneOf": [
                _form(
                    ["origin_ned", "length_m", "width_m"],
                    list(_GEO_ONLY),
                    {"turn_around_distance_m": {"maximum": 0}},
                ),
                *_DRAWN_FORMS,
                {
                    "allOf": [
                        _form(
                            ["corner", "bearing_deg", "length_m", "width_m"],
                            [*_DRAWN, "origin_ned"],
                        ),
                        _DEPTH_OR_ALTITUDE,
                    ]
                },
            ]
        },
    ]
}


class SurveyAreaSpec(RequestModel):
    """The area, in one of five forms, and its lanes.

    - **Local rectangle**: lanes along ``heading_deg`` from ``origin_ned`` (the first
      lane's start, whose depth is the survey depth), stacked across ``width_m`` to
      ``side``; the first and last lanes on the edges.
    - **GeoJSON** (``geojson``): a ``Polygon`` or a ``Feature`` holding one, longitude
      and latitude (deg), holes allowed: the contents of an ``area.geojson`` file.
    - **QGroundControl plan** (``qgc_plan``): a ``.plan`` file's JSON; the polygon of its
      survey ``ComplexItem``, or its geofence inclusion polygon (exclusions inside it
      are holes).
    - **KML** (``kml``): a KML document's text (Google Earth); its one ``Polygon``, outer
      and inner boundaries.
    - **IMC Rows rectangle** (``corner``, ``bearing_deg``, ``length_m``, ``width_m``,
      ``side``): from a latitude/longitude corner along a bearing.

    Give ``lane_spacing_m``, or ``swath_width_m`` and ``overlap`` (spacing = swath
    (1 - overlap)).  The geographic forms also take ``lane_angle_deg`` (default: the
    angle that needs the fewest lanes; the bearing for a corner),
    ``turn_around_distance_m``, ``entry_corner``, and ``depth_m`` or ``altitude_m`` with
    ``seafloor_depth_m`` (a sea floor of constant depth, the only one accepted); their
    lanes lie half an offset inside the edges and concave areas and holes are split
    into boustrophedon cells (docs/missions.md)."""

    origin_ned: Position3 | None = Field(
        None, description="local rectangle: start of the first lane (m, NED); z is the depth"
    )
    heading_deg: AngleDeg = Field(0.0, description="direction of the lanes, from north to east")
    # extents within the service's operating area (MAX_DISTANCE_M, 1000 km): a width
    # of 4e307 m made a turn-around's time scaling overflow (schemathesis)
    length_m: FiniteFloat | None = Field(None, gt=0, le=MAX_DISTANCE_M)
    width_m: FiniteFloat | None = Field(None, gt=0, le=MAX_DISTANCE_M)
    lane_spacing_m: FiniteFloat | None = Field(None, gt=0, le=MAX_DISTANCE_M)
    swath_width_m: FiniteFloat | None = Field(None, gt=0, le=MAX_DISTANCE_M)
    overlap: FiniteFloat | None = Field(None, ge=0, lt=1, description="fraction of the swath")
    side: Literal["starboard", "port"] = "starboard"
    geojson: dict[str, JsonValue] | None = Field(
        None, description="GeoJSON Polygon or Feature (lon, lat in deg; holes allowed)"
    )
    qgc_plan: dict[str, JsonValue] | None = Field(
        None,
        description="a QGroundControl .plan file's JSON: the polygon of its survey item "
        "(ComplexItem, complexItemType survey), or its geofence inclusion polygon",
    )
    kml: str | None = Field(
        None,
        max_length=5_000_000,
        description="a KML document's text: its one Polygon (outerBoundaryIs, and "
        "innerBoundaryIs rings as holes; lon,lat in deg)",
    )
    corner: GeoPoint | None = Field(None, description="IMC Rows: the start corner")
    bearing_deg: AngleDeg | None = Field(
        None, description="IMC Rows: direction of the rows (deg from north to east)"
    )
    origin: GeoPoint | None = Field(
        None,
        description="geodetic origin of the local NED frame (default: the drawn polygon's "
        "first vertex, or the corner)",
    )
    lane_angle_deg: AngleDeg | None = Field(
        None, description="bearing of the lanes (deg); default: fewest lanes (or the bearing)"
    )
    turn_around_distance_m: FiniteFloat = Field(
        0.0, ge=0, le=MAX_DISTANCE_M, description="run-out of each lane past the edge (m)"
    )
    entry_corner: EntryCorner | None = Field(
        None, description="start at the lane end nearest this corner of the bounding box"
    )
    depth_m: FiniteFloat | None = Field(
        None, ge=0, le=MAX_DISTANCE_M, description="depth of the lanes (m)"
    )
    altitude_m: FiniteFloat | None = Field(
        None,
        gt=0,
        le=MAX_DISTANCE_M,
        description="altitude mode: lanes at this height above the sea floor (m)",
    )
    seafloor_depth_m: FiniteFloat | None = Field(
        None,
        gt=0,
        le=MAX_DISTANCE_M,
        description="altitude mode: depth of the sea floor, constant (m)",
    )

    @property
    def kind(self) -> Literal["local", "geojson", "qgc_plan", "kml", "corner"]:
        if self.geojson is not None:
            return "geojson"
        if self.qgc_plan is not None:
            return "qgc_plan"
        if self.kml is not None:
            return "kml"
        if self.corner is not None:
            return "corner"
        return "local"

    model_config = ConfigDict(json_schema_extra=_AREA_SCHEMA)

    @model_validator(mode="after")
    def _one_spacing(self) -> SurveyAreaSpec:
        if self.lane_spacing_m is None and self.swath_width_m is None:
            raise ValueError("give lane_spacing_m, or swath_width_m (and overlap)")
        if self.lane_spacing_m is not None and (
            self.swath_width_m is not None or self.overlap is not None
        ):
            raise ValueError("give lane_spacing_m or swath_width_m and overlap, not both")
        forms = [
            self.origin_ned is not None,
            *(getattr(self, drawn) is not None for drawn in _DRAWN),
            self.corner is not None,
        ]
        if sum(forms) != 1:
            raise ValueError(
                "give one of origin_ned (local rectangle), geojson, qgc_plan, kml or corner"
            )
        if self.kind == "local":
            given = [name for name in _GEO_ONLY if getattr(self, name) is not None]
            if self.turn_around_distance_m:
                given.append("turn_around_distance_m")
            if given:
                raise ValueError(f"{', '.join(given)}: only for a geojson or corner area")
            if self.length_m is None or self.width_m is None:
                raise ValueError("a local rectangle needs length_m and width_m")
        else:
            if self.kind in _DRAWN and (
                self.length_m is not None
                or self.width_m is not None
                or self.bearing_deg is not None
            ):
                raise ValueError("length_m, width_m, bearing_deg: only for a corner area")
            if self.kind == "corner" and (
                self.bearing_deg is None or self.length_m is None or self.width_m is None
            ):
                raise ValueError("a corner area needs bearing_deg, length_m and width_m")
            if (self.depth_m is None) == (self.altitude_m is None):
                raise ValueError("give depth_m, or altitude_m and seafloor_depth_m")
        return self


class SurveyRefineSpec(RefineSolveSpec):
    """Refine every turn-around with the OCP (the survey then runs as a job): the solve
    options of a refinement, applied to each turn.  Each turn is the rest-to-rest
    problem from the end of its lane to the start of the next, in the survey's fluid and
    current, bounded by the actuators' ``max_controls`` and the survey's
    ``limits.max_speed_mps``; congruent turns are solved once (docs/missions.md)."""

    horizon_s: HorizonSpec | None = Field(  # type: ignore[assignment]
        None,
        description="fixed duration T (s) of every turn, or [min, max] (min <= max) for a "
        "free horizon; default: each turn's kinematic duration (fixed for 'energy', free "
        "within [0.2, 2] times it otherwise), or for a turn with no kinematic plan twice the "
        "time to cover its distance and angle at the limits; at least 5 s",
    )
    keep_in: bool = Field(
        True,
        description="drawn areas (geojson, qgc_plan, kml, corner): keep each refined turn "
        "within the area buffered by turn_around_distance_m (a keep-in box in the turn's "
        "frame in its OCP); a turn that cannot is reported with the reason",
    )
    warm_start: Literal["plan", "best", "none"] = Field(
        "plan",
        description="'plan' (default): from the turn's kinematic plan (the straight line "
        "where it has none); 'best': from both, the better kept (about twice the time); "
        "'none': from the straight line (slerped attitude)",
    )


class SurveyRequest(DecouplingRequest):
    """A decoupling request plus the area, the limits and the transect speed."""

    area: SurveyAreaSpec
    limits: OptionalLimits = None
    cruise_rpm: CruiseRpm = None
    control_margin: ControlMargin = 0.1
    profile: Profile = "cubic"
    average_speed_mps: FiniteFloat | None = Field(
        None, ge=1e-3, description="transect duration = length / speed (never below the least)"
    )
    turn_segment_budget: JsonInt = Field(6, ge=1, le=8)
    current_ned_mps: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    tracking: TrackingSpec = Field(
        default_factory=lambda: TrackingSpec(include_gains=False),
        description="every leg is flown in closed loop with its feedback; include_gains "
        "(false by default here: a survey has thousands of legs) adds each leg's samples "
        "and gains to the response",
    )
    refine_turns: SurveyRefineSpec | None = Field(
        None,
        description="refine every turn-around with the OCP, design its gains and fly it in "
        "closed loop: the survey becomes a job (202 and its Location; the job's result is "
        "this response with each refined turn in place of the kinematic one). Slower: one "
        "OCP solve per distinct turn (docs/missions.md)",
    )

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [_EXAMPLE, _GEOJSON_EXAMPLE]}
    )


class TurnRefinementOut(StrictModel):
    """How a turn-around's OCP refinement went (refined surveys only)."""

    status: Literal["refined", "kept", "failed"] = Field(
        description="refined: solved, and its nominal closed loop arrives (the leg is the "
        "refined turn); kept: solved and flown, but only nominally (a disturbed case fails "
        "or ends more than 1 m off) where the kinematic turn holds under every case, so the "
        "leg keeps its kinematic plan; failed: the leg keeps its kinematic plan, reason "
        "says why"
    )
    reason: str
    solver_status: str | None = Field(description="the solver's own status; null if none ran")
    objective: float | None
    iterations: int | None
    horizon_s: float | None
    solve_time_s: float | None = Field(
        description="the solver's time (s), 0 for a turn reused from a congruent one"
    )
    solved_for: int | None = Field(
        description="the congruent turn (leg index) whose refinement this one reuses, moved; "
        "null when solved for this leg"
    )
    max_violation: float | None
    notes: list[str] = Field(default_factory=list)


class SurveyRefinementOut(StrictModel):
    """What the refinement of a survey's turn-arounds did (refined surveys only)."""

    status: Literal["refined", "partial", "failed", "no_turns"] = Field(
        description="refined: every turn-around refined and flown; partial: some refined "
        "or kept, the others failed (all keep the kinematic plan: kept_legs, "
        "failed_legs); failed: none refined or kept; no_turns: a one-lane survey"
    )
    turns: int
    solves: int = Field(description="distinct OCP problems solved (congruent turns share one)")
    refined_legs: list[int]
    kept_legs: list[int] = Field(
        default_factory=list,
        description="turns whose refinement is not robust where the kinematic turn is: "
        "the kinematic turn is kept",
    )
    failed_legs: list[int]
    elapsed_s: float = Field(description="time spent refining and flying the turns (s)")


class SurveyLegOut(StrictModel):
    index: int
    kind: Literal["transect", "turn"]
    status: Literal["planned", "unreachable", "unflyable", "refined"] = Field(
        description="the kinematic plan's status, or 'refined': a turn-around replaced by its "
        "OCP refinement, flown in closed loop (refined surveys)"
    )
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
    segments: list[PlanSegment] = Field(
        description="segment times are from the leg's start: kinematic motions, or a physical "
        "vehicle's trims and maneuvers"
    )
    verification: VerificationOut | None
    samples: SamplesOut | None = Field(
        None,
        description="the leg's reference (times from its start), with include_gains; a "
        "refined turn always carries its refined reference",
    )
    tracking: TrackingOut | None = Field(
        None,
        description="the leg's feedback, with include_gains (a refined turn always carries "
        "it, its gains only with include_gains)",
    )
    refinement: TurnRefinementOut | None = Field(
        None, description="refined surveys: how this turn-around's refinement went"
    )


class SurveyResponse(StrictModel):
    fluid: Literal["ideal", "viscous"]
    origin: GeoPoint | None = Field(
        None, description="geodetic origin of the legs' NED positions (geographic areas)"
    )
    lane_angle_deg: float | None = Field(None, description="bearing of the lanes (deg)")
    cells: int | None = Field(None, description="boustrophedon cells of the area")
    input_names: list[str]
    lane_count: int
    lane_spacing_m: float = Field(description="distance between neighbouring lanes (m)")
    legs: list[SurveyLegOut]
    total_duration_s: float = Field(description="sum of the planned legs (s)")
    needs_refinement: list[int] = Field(
        description="indices of legs that need the OCP (refined surveys: legs still without "
        "a trajectory the closed loop flies)"
    )
    exact: bool = Field(description="no leg needs the OCP (any more)")
    not_robust: list[int] = Field(
        default_factory=list,
        description="indices of the legs the mission flies (planned or refined) whose "
        "closed loop arrives only nominally: a disturbed case (model error, initial "
        "offset, current) fails or ends more than 1 m off (verification.closed_loop."
        "robust is false)",
    )
    least_margin: MarginOut | None = Field(
        None,
        description="the least uncertainty-box margin of the legs the mission flies "
        "(verification.closed_loop.margin; null: none searched)",
    )
    least_margin_leg: int | None = Field(None, description="the leg of least_margin")
    notes: list[str]
    refinement: SurveyRefinementOut | None = Field(
        None, description="refined surveys (refine_turns): what the job's refinements did"
    )
    elapsed_s: float
