"""Request pieces shared by every resource: vehicle, actuators, fluid, poses.

Units are SI; body-velocity 6-vectors are ``(u, v, w, p, q, r)`` (m/s, rad/s);
positions NED (m); quaternions ``(w, x, y, z)`` body to NED; Euler angles ZYX
``(roll, pitch, yaw)`` in degrees.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    JsonValue,
    Tag,
    field_validator,
    model_validator,
)

from models.actuators import TORPEDO_PRESETS
from models.remus100 import PHYSICAL_PRESETS
from models.vehicle import VEHICLE_PRESETS

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


def _integral(value: object) -> object:
    # JSON Schema's integer is any number with a zero fraction: 7.0 is one, "7" and true
    # are not (strict mode refuses those)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


JsonInt = Annotated[int, BeforeValidator(_integral)]
Vector3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]
Vector6 = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]
Quaternion = Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)]

# -- the bounds the service works within -------------------------------------------
#
# A request inside them is served (or answered with a documented domain problem); outside
# them the arithmetic leaves the doubles (a speed limit of 5e-324 m/s makes every duration
# infinite), so the schema, not a failed solve, refuses them.  They are physical: an
# operating area of 1000 km, vehicles up to 10^7 kg, speeds and rates to 100.
MAX_DISTANCE_M = 1e6  # NED positions, survey extents
MAX_BODY_OFFSET_M = 1e3  # points on the body (thrusters, C_G, C_B), fin arms
MAX_PHYSICAL = 1e9  # masses, inertias, drag, weights, forces, control bounds
MIN_MASS = 1e-3  # kg: also the least diagonal entry of a metric (kg or kg m^2)
MAX_SPEED_MPS = 100.0  # speed limits, currents
MAX_RATE_RADPS = 100.0
MIN_LIMIT = 1e-3  # least speed (m/s) and rate (rad/s) limit
MAX_FIELD = 1e6  # entries of velocity fields and candidates (per unit control)
MAX_ANGLE_DEG = 3600.0


def _within(lo: float, hi: float) -> Any:
    return Field(allow_inf_nan=False, ge=lo, le=hi)


Distance = Annotated[float, _within(-MAX_DISTANCE_M, MAX_DISTANCE_M)]
BodyOffset = Annotated[float, _within(-MAX_BODY_OFFSET_M, MAX_BODY_OFFSET_M)]
SpeedComponent = Annotated[float, _within(-MAX_SPEED_MPS, MAX_SPEED_MPS)]
AngleDeg = Annotated[float, _within(-MAX_ANGLE_DEG, MAX_ANGLE_DEG)]
FieldEntry = Annotated[float, _within(-MAX_FIELD, MAX_FIELD)]
PhysicalEntry = Annotated[float, _within(-MAX_PHYSICAL, MAX_PHYSICAL)]
NonNegativePhysical = Annotated[float, _within(0.0, MAX_PHYSICAL)]
PositivePhysical = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=MAX_PHYSICAL)]
MassLike = Annotated[float, _within(MIN_MASS, MAX_PHYSICAL)]
SpeedLimit = Annotated[float, _within(MIN_LIMIT, MAX_SPEED_MPS)]
RateLimit = Annotated[float, _within(MIN_LIMIT, MAX_RATE_RADPS)]
SampleStep = Annotated[float, _within(1e-3, 3600.0)]  # s

Position3 = Annotated[list[Distance], Field(min_length=3, max_length=3)]
BodyPoint3 = Annotated[list[BodyOffset], Field(min_length=3, max_length=3)]
Current3 = Annotated[list[SpeedComponent], Field(min_length=3, max_length=3)]
Angles3 = Annotated[list[AngleDeg], Field(min_length=3, max_length=3)]
Direction3 = Annotated[list[FieldEntry], Field(min_length=3, max_length=3)]
Quaternion4 = Annotated[list[FieldEntry], Field(min_length=4, max_length=4)]
Field6 = Annotated[list[FieldEntry], Field(min_length=6, max_length=6)]
PhysicalVector6 = Annotated[list[PhysicalEntry], Field(min_length=6, max_length=6)]
PositiveVector6 = Annotated[list[MassLike], Field(min_length=6, max_length=6)]
NonNegativeVector6 = Annotated[list[NonNegativePhysical], Field(min_length=6, max_length=6)]

Fluid = Literal["ideal", "viscous"]

REMUS_METRIC: list[JsonValue] = [31.43, 66.0, 66.0, 0.0704, 4.88, 4.88]
REMUS_DRAG: list[JsonValue] = [3.9, 131.0, 131.0, 0.13, 188.0, 94.0]


class StrictModel(BaseModel):
    """Unknown fields are errors: a typo must not be silently ignored."""

    model_config = ConfigDict(extra="forbid")


class RequestModel(StrictModel):
    """A request part: unknown fields and wrong JSON types are errors.  Strict types: the
    schema's ``number`` takes no ``false``, its ``integer`` no ``"3"``; what the
    OpenAPI document forbids, the service refuses."""

    model_config = ConfigDict(extra="forbid", strict=True)


def _known(kind: str, names: tuple[str, ...] | list[str]) -> AfterValidator:
    def check(value: str) -> str:
        if value not in names:
            raise ValueError(f"unknown {kind} {value!r} (known: {', '.join(sorted(names))})")
        return value

    return AfterValidator(check)


# Names from the models' registries, so that a preset added there is in the schema.
VehiclePreset = Annotated[
    str,
    Field(json_schema_extra={"enum": sorted(VEHICLE_PRESETS)}),
    _known("vehicle preset", sorted(VEHICLE_PRESETS)),
]
ACTUATOR_PRESET_NAMES = [*TORPEDO_PRESETS, *PHYSICAL_PRESETS]
ActuatorPreset = Annotated[
    str,
    Field(json_schema_extra={"enum": ACTUATOR_PRESET_NAMES}),
    _known("preset", ACTUATOR_PRESET_NAMES),
]


def _metric_form(value: object) -> str:
    rows = isinstance(value, list) and bool(value) and isinstance(value[0], list)
    return "MetricMatrix" if rows else "MetricDiagonal"


# Tagged unions (callable discriminators) validate one member only, so an error names
# one path; ``service.errors.UNION_TAGS`` lists the tags, which error paths leave out.
MetricSpec = Annotated[
    Annotated[PositiveVector6, Tag("MetricDiagonal")]
    | Annotated[
        Annotated[list[PhysicalVector6], Field(min_length=6, max_length=6)],
        Tag("MetricMatrix"),
    ],
    Discriminator(_metric_form),
]


class VehicleParameters(RequestModel):
    """A vehicle given by its parameters (see ``models.vehicle.Vehicle``)."""

    name: str = Field("custom", max_length=100)
    mass_kg: MassLike = Field(description="dry mass m (kg)")
    metric: MetricSpec = Field(
        description="kinetic-energy metric G with added mass: 6 numbers for "
        "diag(m1, m2, m3, j1, j2, j3) (kg, kg m^2), or a symmetric positive-definite 6x6 "
        "matrix (positive definiteness, and a smallest eigenvalue above 1e-12 times the "
        "largest, are checked by the service: a domain error otherwise)"
    )
    drag: NonNegativeVector6 = Field(description="quadratic drag D_1..D_6 >= 0 (kg/m, kg m^2)")
    weight_n: NonNegativePhysical | None = Field(None, description="W (N); default m g")
    buoyancy_n: NonNegativePhysical | None = Field(None, description="B (N); default W")
    cg_m: BodyPoint3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="r_G, body (m)")
    cb_m: BodyPoint3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="r_B, body (m)")

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        json_schema_extra={
            "examples": [
                {"name": "remus-like", "mass_kg": 30.5, "metric": REMUS_METRIC, "drag": REMUS_DRAG}
            ]
        },
    )


class VehiclePresetParameters(RequestModel):
    """The preset's parameters (only ``remus100`` has any)."""

    net_buoyancy_n: Annotated[float, _within(-50.0, 50.0)] | None = Field(
        None,
        description="remus100: buoyancy minus weight (N, positive floats up; default 7, "
        "the mission's ballast; Prestero's stern-plane trials ran at 2.26)",
    )

    def given(self) -> dict[str, float]:
        """The parameters the request sets."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class VehiclePresetWithParameters(RequestModel):
    """A vehicle preset with parameters: ``{"preset": "remus100", "parameters":
    {"net_buoyancy_n": 2.26}}``."""

    preset: VehiclePreset
    parameters: VehiclePresetParameters = Field(
        default_factory=lambda: VehiclePresetParameters.model_validate({})
    )


def _vehicle_form(value: object) -> str:
    # called on the request's JSON when validating and on the model when serialising
    if isinstance(value, str):
        return "VehiclePreset"
    if isinstance(value, VehiclePresetWithParameters) or (
        isinstance(value, dict) and "preset" in value
    ):
        return "VehiclePresetWithParameters"
    return "VehicleParameters"


VehicleSpec = Annotated[
    Annotated[VehiclePreset, Tag("VehiclePreset")]
    | Annotated[VehiclePresetWithParameters, Tag("VehiclePresetWithParameters")]
    | Annotated[VehicleParameters, Tag("VehicleParameters")],
    Discriminator(_vehicle_form),
    Field(
        description="a preset name (GET /v1/vehicles lists them), a preset with its "
        "parameters, or the vehicle's parameters",
        examples=["remus100-paper"],
    ),
]


class ThrusterSpec(RequestModel):
    """A force actuator (thruster, or a fin whose lift is the control) on the body."""

    name: str = Field(max_length=50)
    position_m: BodyPoint3 = Field(description="point of application, body frame (m)")
    direction: Direction3 = Field(
        description="direction of the force, body frame (normalised; not zero)"
    )
    max_force_n: PositivePhysical | None = None


class PhysicalActuatorSpec(RequestModel):
    """One physical actuator: a ``propeller`` (commanded in rpm), a ``rudder`` or
    ``stern_planes`` pair (commanded in degrees; REMUS 100 coefficients), or a
    ``thruster`` (newtons).  A fin pair with ``jammed_deg`` is no command but a fixed
    deflection (a failure); leave an actuator out to remove it."""

    kind: Literal["propeller", "rudder", "stern_planes", "thruster"]
    name: str | None = Field(None, max_length=50, description="default: the kind")
    max_rpm: FiniteFloat | None = Field(None, gt=0, le=5000, description="propeller limit")
    max_rate_rpm_per_s: PositivePhysical | None = None
    max_deflection_deg: FiniteFloat | None = Field(None, gt=0, le=90, description="fin limit")
    max_rate_deg_s: PositivePhysical | None = Field(None, description="fin rate limit")
    jammed_deg: FiniteFloat | None = Field(
        None, ge=-90, le=90, description="a jammed fin's fixed deflection (deg), in the model's "
        "convention (Prestero's, as every fin angle of the API): a positive rudder turns to "
        "port (N_uudr < 0), a positive stern plane pitches the nose down (docs/replanning.md)",
    )  # fmt: skip
    position_m: BodyPoint3 | None = Field(None, description="thruster: point, body frame (m)")
    direction: Direction3 | None = Field(None, description="thruster: direction, body frame")
    max_force_n: PositivePhysical | None = Field(None, description="thruster limit (N)")


ACTUATOR_SOURCES = ("preset", "coordinates", "fields", "thrusters", "physical")

# ``null`` for a source a variant does not use: a request written against the older
# schema (one object with all four sources, the unused ones null) still reads, and so
# does every stored job's request.
_NOT_THIS_SOURCE = "not with this source; null or absent"


class _ActuatorsBase(RequestModel):
    names: list[str] | None = Field(None, description="one name per input")
    max_controls: list[PositivePhysical] | None = Field(
        None, description="one bound per input, |sigma_a| <= max_controls[a] (N or N m)"
    )


class TorpedoParameters(RequestModel):
    """Geometry and gains of the torpedo presets (``models.actuators.torpedo_wrenches``);
    each left out takes its default (``GET /v1/actuator-sets`` lists them)."""

    pitch_gain: BodyOffset | None = Field(None, description="phi of T2 (m)")
    yaw_gain: BodyOffset | None = Field(None, description="psi of T3 (m)")
    roll_gain: BodyOffset | None = Field(None, description="theta of T4 (m)")
    rudder_angle_rad: Annotated[float, _within(-10.0, 10.0)] | None = Field(
        None, description="a of T5 (rad)"
    )
    rudder_arm_m: BodyOffset | None = Field(None, description="d of T5 (m)")
    rudder_jammed_deg: Annotated[float, _within(-90.0, 90.0)] | None = Field(
        None,
        description="remus100-rudder-jammed: the rudder's fixed deflection (deg); "
        "positive turns to port, as every rudder angle of the API (docs/replanning.md)",
    )

    def given(self) -> dict[str, float]:
        """The parameters the request sets."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class PresetActuators(_ActuatorsBase):
    """A preset: the paper's torpedo sets ``torpedo-surge-rudder`` (T1, T5),
    ``torpedo-surge-pitch-yaw`` (T1, T2, T3), ``torpedo-surge-roll-pitch-yaw`` (T1..T4),
    with ``parameters`` among ``pitch_gain``, ``yaw_gain``, ``roll_gain``,
    ``rudder_angle_rad``, ``rudder_arm_m``; or a physical REMUS 100 set
    ``remus100-fins`` (propeller, rudder, stern planes), ``remus100-no-rudder``,
    ``remus100-rudder-jammed`` (``parameters``: ``rudder_jammed_deg``, default 5)."""

    preset: ActuatorPreset = Field(examples=["torpedo-surge-rudder"])
    parameters: TorpedoParameters = Field(
        default_factory=lambda: TorpedoParameters.model_validate({})
    )
    coordinates: None = Field(None, description=_NOT_THIS_SOURCE)
    fields: None = Field(None, description=_NOT_THIS_SOURCE)
    thrusters: None = Field(None, description=_NOT_THIS_SOURCE)
    physical: None = Field(None, description=_NOT_THIS_SOURCE)


_NoParameters = Annotated[
    dict[str, FiniteFloat], Field(max_length=0, description="only presets take parameters")
]


class CoordinateActuators(_ActuatorsBase):
    """The paper's coordinate inputs I_i^-1, 1-based (1-3 forces along, 4-6 torques
    about the body axes)."""

    coordinates: list[Annotated[int, Field(ge=1, le=6), BeforeValidator(_integral)]] = Field(
        min_length=1,
        max_length=6,
        json_schema_extra={"uniqueItems": True},
        examples=[[1, 5, 6]],
    )
    preset: None = Field(None, description=_NOT_THIS_SOURCE)
    parameters: _NoParameters = Field(default_factory=dict)
    fields: None = Field(None, description=_NOT_THIS_SOURCE)
    thrusters: None = Field(None, description=_NOT_THIS_SOURCE)
    physical: None = Field(None, description=_NOT_THIS_SOURCE)

    @field_validator("coordinates")
    @classmethod
    def _distinct(cls, value: list[int]) -> list[int]:
        if len(set(value)) != len(value):
            raise ValueError("coordinates must be distinct")
        return value


class FieldActuators(_ActuatorsBase):
    """Input vector fields, each a body-velocity 6-vector per unit control."""

    fields: list[Field6] = Field(min_length=1, max_length=6)
    preset: None = Field(None, description=_NOT_THIS_SOURCE)
    parameters: _NoParameters = Field(default_factory=dict)
    coordinates: None = Field(None, description=_NOT_THIS_SOURCE)
    thrusters: None = Field(None, description=_NOT_THIS_SOURCE)
    physical: None = Field(None, description=_NOT_THIS_SOURCE)


class ThrusterActuators(_ActuatorsBase):
    """Force actuators placed on the body (paper Remark 3)."""

    thrusters: list[ThrusterSpec] = Field(min_length=1, max_length=12)
    preset: None = Field(None, description=_NOT_THIS_SOURCE)
    parameters: _NoParameters = Field(default_factory=dict)
    coordinates: None = Field(None, description=_NOT_THIS_SOURCE)
    fields: None = Field(None, description=_NOT_THIS_SOURCE)
    physical: None = Field(None, description=_NOT_THIS_SOURCE)


class PhysicalActuators(_ActuatorsBase):
    """Physical actuators (commands in rpm and degrees at the API, their force depending
    on the state; names and limits are in the entries)."""

    physical: list[PhysicalActuatorSpec] = Field(min_length=1, max_length=12)
    preset: None = Field(None, description=_NOT_THIS_SOURCE)
    parameters: _NoParameters = Field(default_factory=dict)
    coordinates: None = Field(None, description=_NOT_THIS_SOURCE)
    fields: None = Field(None, description=_NOT_THIS_SOURCE)
    thrusters: None = Field(None, description=_NOT_THIS_SOURCE)


def _given_sources(value: object) -> list[str]:
    if isinstance(value, dict):
        return [k for k in ACTUATOR_SOURCES if value.get(k) is not None]
    return [k for k in ACTUATOR_SOURCES if getattr(value, k, None) is not None]


_ACTUATOR_TAGS = {
    "preset": "PresetActuators",
    "coordinates": "CoordinateActuators",
    "fields": "FieldActuators",
    "thrusters": "ThrusterActuators",
    "physical": "PhysicalActuators",
}


def _actuator_source(value: object) -> str | None:
    """The discriminator: the variant of the one source key given (not null)."""
    given = _given_sources(value)
    return _ACTUATOR_TAGS[given[0]] if len(given) == 1 else None


def _exactly_one_source(value: object) -> object:
    given = _given_sources(value)
    if isinstance(value, dict | BaseModel) and len(given) != 1:
        raise ValueError(
            "give exactly one of preset, coordinates, fields, thrusters, physical (got "
            + (", ".join(given) or "none")
            + ")"
        )
    return value


ActuatorSpec = Annotated[
    Annotated[PresetActuators, Tag("PresetActuators")]
    | Annotated[CoordinateActuators, Tag("CoordinateActuators")]
    | Annotated[FieldActuators, Tag("FieldActuators")]
    | Annotated[ThrusterActuators, Tag("ThrusterActuators")]
    | Annotated[PhysicalActuators, Tag("PhysicalActuators")],
    Discriminator(
        _actuator_source,
        custom_error_type="actuator_source",
        custom_error_message="give an object with exactly one of preset, coordinates, fields, "
        "thrusters, physical",
    ),
    BeforeValidator(_exactly_one_source),
    Field(
        description="exactly one of preset, coordinates, fields, thrusters, physical (the "
        "others null or absent), with optional names and max_controls, one per input",
        examples=[
            {"preset": "torpedo-surge-rudder", "max_controls": [20.0, 20.0]},
            {"coordinates": [1, 5, 6]},
        ],
    ),
]
"""The working actuators: one of four sources, told apart by which key is given."""


class PoseSpec(RequestModel):
    """A configuration: NED position and an attitude as a quaternion or ZYX Euler angles."""

    position: Position3 = Field(description="NED position (m)")
    quaternion: Quaternion4 | None = Field(
        None, description="(w, x, y, z), body to NED; normalised if not unit"
    )
    euler_deg: Angles3 | None = Field(None, description="ZYX (roll, pitch, yaw) in degrees")

    @model_validator(mode="after")
    def _one_attitude(self) -> PoseSpec:
        # a zero quaternion is a domain error (service.usecases.convert.to_pose): no schema says it
        if self.quaternion is not None and self.euler_deg is not None:
            raise ValueError("give quaternion or euler_deg, not both")
        return self

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        json_schema_extra={
            "examples": [{"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}],
            # what _one_attitude checks (null counts as absent)
            "anyOf": [
                {"properties": {"quaternion": {"type": "null"}}},
                {"properties": {"euler_deg": {"type": "null"}}},
            ],
        },
    )
