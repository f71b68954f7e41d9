"""Schemas of the decoupling analysis (``POST /v1/decoupling``, ``auvplan decoupling``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from service.schemas.common import (
    ActuatorSpec,
    Field6,
    Fluid,
    RequestModel,
    StrictModel,
    Vector6,
    VehicleSpec,
)


class DecouplingRequest(RequestModel):
    """A vehicle, its working actuators, the fluid, and optional candidate fields to check."""

    vehicle: VehicleSpec = "remus100-paper"
    actuators: ActuatorSpec
    fluid: Fluid = Field("viscous", description="'ideal' (no drag) or 'viscous' (-D v|v|)")
    candidates: list[Field6] = Field(
        default_factory=list, max_length=100, description="body-velocity 6-vectors to check"
    )

    model_config = {
        "extra": "forbid",
        "json_schema_extra": {
            "examples": [
                {
                    "vehicle": "remus100-paper",
                    "actuators": {"preset": "torpedo-surge-rudder"},
                    "fluid": "viscous",
                    "candidates": [[1, 0, 0, 0, 0, 0], [0.2, 0.1, 0, 0, 0, -1]],
                }
            ]
        },
    }


class FamilyOut(StrictModel):
    """One family of decoupling fields.

    ``subspace``: every combination of ``basis`` is decoupling.  ``ray``: positive
    multiples of ``basis[0]`` only.  ``cone``: ``V = sum_k y_k basis[k]`` with
    ``y^T Q y = 0`` for every ``Q`` in ``equations`` and ``s * V[i] >= 0`` for every
    ``[i, s]`` in ``sign_conditions`` (0-based components)."""

    kind: Literal["subspace", "ray", "cone"]
    dimension: int = Field(description="dimension of the linear span of the family")
    basis: list[Vector6]
    equations: list[list[list[float]]] = Field(default_factory=list)
    sign_conditions: list[tuple[int, int]] = Field(default_factory=list)
    members: list[Vector6] = Field(description="unit-norm members, each verified decoupling")
    description: str


class CandidateOut(StrictModel):
    field: Vector6
    in_span: bool
    span_residual: float = Field(description="relative distance of V from span Y")
    decoupling: bool
    residual: float = Field(description="relative part of nabla~_V V outside span Y")


class DecouplingResponse(StrictModel):
    fluid: Fluid
    input_names: list[str]
    input_fields: list[Vector6] = Field(description="one body-velocity 6-vector per input")
    fully_actuated: bool
    families: list[FamilyOut]
    candidates: list[CandidateOut]
    kinematically_controllable: bool
    lie_algebra_dimension: int
    missing_directions: list[Vector6] = Field(
        description="orthonormal basis of the directions of se(3) the Lie algebra leaves out"
    )
    missing_direction_names: list[str] = Field(
        description="the same in words: an axis (surge, sway, heave, roll, pitch, yaw) or a vector"
    )
    elapsed_s: float
