"""Request pieces shared by every resource: vehicle, actuators, fluid, poses.

Units are SI; body-velocity 6-vectors are ``(u, v, w, p, q, r)`` (m/s, rad/s);
positions NED (m); quaternions ``(w, x, y, z)`` body to NED; Euler angles ZYX
``(roll, pitch, yaw)`` in degrees.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue, field_validator, model_validator

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Vector3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]
Vector6 = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]
Quaternion = Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)]

Fluid = Literal["ideal", "viscous"]

REMUS_METRIC: list[JsonValue] = [31.43, 66.0, 66.0, 0.0704, 4.88, 4.88]
REMUS_DRAG: list[JsonValue] = [3.9, 131.0, 131.0, 0.13, 188.0, 94.0]


class StrictModel(BaseModel):
    """Unknown fields are errors: a typo must not be silently ignored."""

    model_config = ConfigDict(extra="forbid")


class VehicleParameters(StrictModel):
    """A vehicle given by its parameters (see ``models.vehicle.Vehicle``)."""

    name: str = Field("custom", max_length=100)
    mass_kg: FiniteFloat = Field(gt=0, description="dry mass m (kg)")
    metric: list[FiniteFloat] | list[Vector6] = Field(
        description="kinetic-energy metric G with added mass: 6 numbers for "
        "diag(m1, m2, m3, j1, j2, j3) (kg, kg m^2), or a symmetric positive-definite 6x6 matrix"
    )
    drag: Vector6 = Field(description="quadratic drag D_1..D_6 >= 0 (kg/m, kg m^2)")
    weight_n: FiniteFloat | None = Field(None, ge=0, description="W (N); default m g")
    buoyancy_n: FiniteFloat | None = Field(None, ge=0, description="B (N); default W")
    cg_m: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="r_G, body (m)")
    cb_m: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="r_B, body (m)")

    @field_validator("metric")
    @classmethod
    def _metric_shape(
        cls, value: list[float] | list[list[float]]
    ) -> list[float] | list[list[float]]:
        if len(value) != 6:
            raise ValueError("metric needs 6 numbers (a diagonal) or 6 rows of 6 (a matrix)")
        return value

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"name": "remus-like", "mass_kg": 30.5, "metric": REMUS_METRIC, "drag": REMUS_DRAG}
            ]
        },
    )


VehicleSpec = Annotated[
    str | VehicleParameters,
    Field(
        description="a preset name (e.g. 'remus100-paper') or the vehicle's parameters",
        examples=["remus100-paper"],
    ),
]


class ThrusterSpec(StrictModel):
    """A force actuator (thruster, or a fin whose lift is the control) on the body."""

    name: str = Field(max_length=50)
    position_m: Vector3 = Field(description="point of application, body frame (m)")
    direction: Vector3 = Field(description="direction of the force, body frame")
    max_force_n: FiniteFloat | None = Field(None, gt=0)


class PhysicalActuatorSpec(StrictModel):
    """One physical actuator: a ``propeller`` (commanded in rpm), a ``rudder`` or
    ``stern_planes`` pair (commanded in degrees; REMUS 100 coefficients), or a
    ``thruster`` (newtons).  A fin pair with ``jammed_deg`` is no command but a fixed
    deflection (a failure); leave an actuator out to remove it."""

    kind: Literal["propeller", "rudder", "stern_planes", "thruster"]
    name: str | None = Field(None, max_length=50, description="default: the kind")
    max_rpm: FiniteFloat | None = Field(None, gt=0, le=5000, description="propeller limit")
    max_rate_rpm_per_s: FiniteFloat | None = Field(None, gt=0)
    max_deflection_deg: FiniteFloat | None = Field(None, gt=0, le=90, description="fin limit")
    max_rate_deg_s: FiniteFloat | None = Field(None, gt=0, description="fin rate limit")
    jammed_deg: FiniteFloat | None = Field(None, ge=-90, le=90, description="a jammed fin")
    position_m: Vector3 | None = Field(None, description="thruster: point, body frame (m)")
    direction: Vector3 | None = Field(None, description="thruster: direction, body frame")
    max_force_n: FiniteFloat | None = Field(None, gt=0, description="thruster limit (N)")


class ActuatorSpec(StrictModel):
    """Exactly one of ``preset``, ``coordinates``, ``fields``, ``thrusters``, ``physical``.

    ``preset``: one of ``torpedo-surge-rudder`` (paper T1, T5),
    ``torpedo-surge-pitch-yaw`` (T1, T2, T3), ``torpedo-surge-roll-pitch-yaw``
    (T1..T4), with ``parameters`` among ``pitch_gain``, ``yaw_gain``, ``roll_gain``,
    ``rudder_angle_rad``, ``rudder_arm_m``; or a physical REMUS 100 set
    ``remus100-fins`` (propeller, rudder, stern planes), ``remus100-no-rudder``,
    ``remus100-rudder-jammed`` (``parameters``: ``rudder_jammed_deg``, default 5).
    ``physical``: a list of physical actuators (commands in rpm and degrees at the
    API, their force depending on the state).  ``coordinates``: the paper's I_i^-1,
    1-based (1-3 forces along, 4-6 torques about the body axes).  ``fields``: input
    vector fields, each a body-velocity 6-vector per unit control.
    """

    preset: str | None = Field(None, examples=["torpedo-surge-rudder"])
    parameters: dict[str, FiniteFloat] = Field(default_factory=dict)
    coordinates: list[int] | None = Field(None, min_length=1, max_length=6, examples=[[1, 5, 6]])
    fields: list[Vector6] | None = Field(None, min_length=1, max_length=6)
    thrusters: list[ThrusterSpec] | None = Field(None, min_length=1, max_length=12)
    physical: list[PhysicalActuatorSpec] | None = Field(None, min_length=1, max_length=12)
    names: list[str] | None = Field(None, description="one name per input")
    max_controls: list[FiniteFloat] | None = Field(
        None, description="one bound per input, |sigma_a| <= max_controls[a] (N or N m)"
    )

    @model_validator(mode="after")
    def _exactly_one_source(self) -> ActuatorSpec:
        sources = ("preset", "coordinates", "fields", "thrusters", "physical")
        given = [k for k in sources if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of preset, coordinates, fields, thrusters, physical (got "
                + (", ".join(given) or "none")
                + ")"
            )
        return self

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"preset": "torpedo-surge-rudder", "max_controls": [20.0, 20.0]},
                {"coordinates": [1, 5, 6]},
            ]
        },
    )


class PoseSpec(StrictModel):
    """A configuration: NED position and an attitude as a quaternion or ZYX Euler angles."""

    position: Vector3 = Field(description="NED position (m)")
    quaternion: Quaternion | None = Field(
        None, description="(w, x, y, z), body to NED; normalised if not unit"
    )
    euler_deg: Vector3 | None = Field(None, description="ZYX (roll, pitch, yaw) in degrees")

    @model_validator(mode="after")
    def _one_attitude(self) -> PoseSpec:
        if self.quaternion is not None and self.euler_deg is not None:
            raise ValueError("give quaternion or euler_deg, not both")
        if self.quaternion is not None:
            if math.sqrt(sum(c * c for c in self.quaternion)) < 1e-9:
                raise ValueError("quaternion has zero norm and cannot be normalised")
        return self

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}]},
    )
