"""``POST /v1/connection``: the covariant-derivative tables of a vehicle."""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter

from models.connection import christoffel_table, drag_tensor, input_covariant_table
from service.errors import PROBLEM_RESPONSES
from service.schemas.presets import ConnectionRequest, ConnectionResponse, TableEntry
from service.usecases.convert import to_actuators, to_vehicle

router = APIRouter(prefix="/v1/connection", tags=["analysis"], responses=PROBLEM_RESPONSES)


def _nested(array: np.ndarray) -> list:  # type: ignore[type-arg]
    return np.asarray(array, dtype=float).tolist()  # type: ignore[no-any-return]


def run_connection(request: ConnectionRequest) -> ConnectionResponse:
    vehicle = to_vehicle(request.vehicle)
    table = christoffel_table(vehicle.metric)
    scale = max(float(np.abs(table).max()), 1e-300)
    nonzero = [
        TableEntry(i=i, j=j, value=_nested(table[i, j]))
        for i in range(6)
        for j in range(6)
        if np.abs(table[i, j]).max() > 1e-12 * scale
    ]
    names: list[str] = []
    inputs: list = []  # type: ignore[type-arg]
    if request.actuators is not None:
        actuators = to_actuators(request.actuators, vehicle)
        names = list(actuators.names)
        inputs = _nested(input_covariant_table(vehicle.metric, actuators.fields))
    drag = None
    if request.drag_signs is not None:
        signs = np.sign(np.asarray(request.drag_signs, dtype=float))
        drag = _nested(drag_tensor(vehicle.metric, vehicle.drag, signs))
    return ConnectionResponse(
        vehicle=vehicle.name,
        standard=_nested(table),
        nonzero=nonzero,
        input_names=names,
        inputs=inputs,
        drag_signs=request.drag_signs,
        drag=drag,
    )


@router.post(
    "",
    response_model=ConnectionResponse,
    summary="Levi-Civita connection nabla_{X_i} X_j (paper Table 1), input and drag tables",
)
def connection(request: ConnectionRequest) -> ConnectionResponse:
    return run_connection(request)
