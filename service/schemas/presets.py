"""Schemas of the presets (``GET /v1/vehicles``, ``GET /v1/actuator-sets``) and of the
connection tables (``POST /v1/connection``)."""

from __future__ import annotations

from pydantic import Field

from service.schemas.common import (
    ActuatorSpec,
    RequestModel,
    StrictModel,
    Vector3,
    Vector6,
    VehicleSpec,
)


class CoefficientOut(StrictModel):
    """A published model coefficient and where it is printed."""

    symbol: str
    value: float
    unit: str
    source: str


class LiftEntryOut(StrictModel):
    """One entry of the bilinear force tensor: ``F_i += value * xi_j * xi_k``."""

    component: str = Field(description="X, Y, Z, K, M or N")
    first: str = Field(description="u, v, w, p, q or r")
    second: str
    value: float


class VehicleOut(StrictModel):
    """A vehicle's parameters, SI units, body frame."""

    name: str
    description: str = ""
    mass_kg: float
    metric: list[Vector6] = Field(description="kinetic-energy metric G with added mass (6x6)")
    drag: Vector6 = Field(description="quadratic drag D_1..D_6 (kg/m, kg m^2)")
    weight_n: float
    buoyancy_n: float
    cg_m: Vector3
    cb_m: Vector3
    has_restoring_forces: bool
    drag_coupling: list[Vector6] | None = Field(
        None, description="cross quadratic drag C: force -C (xi|xi|) (physical models only)"
    )
    lift: list[LiftEntryOut] = Field(
        default_factory=list,
        description="forces bilinear in the velocity beyond the metric's (body and fin lift)",
    )
    coefficients: list[CoefficientOut] = Field(
        default_factory=list, description="the published coefficients, each with its source"
    )

    model_config = {
        "extra": "forbid",
        "json_schema_extra": {
            "examples": [
                {
                    "name": "remus100-paper",
                    "description": "REMUS 100 of the paper (Section 6, eq. 42)",
                    "mass_kg": 30.5,
                    "metric": [
                        [31.43, 0, 0, 0, 0, 0],
                        [0, 66.0, 0, 0, 0, 0],
                        [0, 0, 66.0, 0, 0, 0],
                        [0, 0, 0, 0.0704, 0, 0],
                        [0, 0, 0, 0, 4.88, 0],
                        [0, 0, 0, 0, 0, 4.88],
                    ],
                    "drag": [3.9, 131.0, 131.0, 0.13, 188.0, 94.0],
                    "weight_n": 299.205,
                    "buoyancy_n": 299.205,
                    "cg_m": [0, 0, 0],
                    "cb_m": [0, 0, 0],
                    "has_restoring_forces": False,
                }
            ]
        },
    }


class InputOut(StrictModel):
    name: str
    unit: str
    field: Vector6 = Field(description="input vector field, body-velocity 6-vector per unit")
    wrench: Vector6 = Field(description="generalised force per unit control, G @ field")
    max_control: float | None = Field(None, description="bound |sigma| (None: unbounded)")


class ActuatorSetOut(StrictModel):
    """An actuator preset as it acts on ``vehicle``."""

    name: str
    description: str
    vehicle: str
    spec: ActuatorSpec = Field(description="how to ask for this set in a request")
    parameters: dict[str, float] = Field(default_factory=dict, description="defaults")
    inputs: list[InputOut]


class ConnectionRequest(RequestModel):
    """A vehicle and, optionally, its actuators."""

    vehicle: VehicleSpec = "remus100-paper"
    actuators: ActuatorSpec | None = Field(
        None, description="also give nabla_{Y_a} Y_b for these input fields"
    )
    drag_signs: Vector6 | None = Field(
        None, description="sign pattern s of an orthant of velocities for the drag tensor"
    )

    model_config = {
        "extra": "forbid",
        "json_schema_extra": {
            "examples": [
                {
                    "vehicle": "remus100-paper",
                    "actuators": {"preset": "torpedo-surge-rudder"},
                    "drag_signs": [1, 1, 1, 1, 1, 1],
                }
            ]
        },
    }


class TableEntry(StrictModel):
    i: int = Field(description="0-based index of the first field")
    j: int = Field(description="0-based index of the second field")
    value: Vector6


class ConnectionResponse(StrictModel):
    """``standard[i][j] = nabla_{X_i} X_j`` (paper Table 1, numerically) in the standard
    basis X_1..X_6 = (e_u, e_v, e_w, e_p, e_q, e_r); ``inputs[a][b] = nabla_{Y_a} Y_b``;
    ``drag[i][j][k]``: component i of Delta_s(X_j, X_k); ``nonzero`` lists the non-zero
    entries of ``standard`` for reading."""

    vehicle: str
    standard: list[list[Vector6]]
    nonzero: list[TableEntry]
    input_names: list[str] = Field(default_factory=list)
    inputs: list[list[Vector6]] = Field(default_factory=list)
    drag_signs: Vector6 | None = None
    drag: list[list[Vector6]] | None = None
