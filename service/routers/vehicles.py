"""``GET /v1/vehicles``: the vehicle presets, with their parameters."""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter

from models.vehicle import VEHICLE_PRESETS, Vehicle
from service.errors import NOT_FOUND_RESPONSES, NotFound
from service.schemas.presets import CoefficientOut, LiftEntryOut, VehicleOut

router = APIRouter(prefix="/v1/vehicles", tags=["presets"])


FORCES, VELOCITIES = "XYZKMN", "uvwpqr"


def vehicle_out(vehicle: Vehicle, description: str = "") -> VehicleOut:
    lift = [
        LiftEntryOut(
            component=FORCES[i], first=VELOCITIES[j], second=VELOCITIES[k], value=float(value)
        )
        for (i, j, k), value in np.ndenumerate(vehicle.lift)
        if value != 0.0
    ]
    return VehicleOut(
        name=vehicle.name,
        description=description,
        mass_kg=vehicle.mass_kg,
        metric=[[float(v) for v in row] for row in vehicle.metric],
        drag=[float(v) for v in vehicle.drag],
        weight_n=vehicle.weight_n,
        buoyancy_n=vehicle.buoyancy_n,
        cg_m=[float(v) for v in vehicle.cg_m],
        cb_m=[float(v) for v in vehicle.cb_m],
        has_restoring_forces=vehicle.has_restoring_forces,
        drag_coupling=[[float(v) for v in row] for row in vehicle.drag_coupling]
        if vehicle.has_lift
        else None,
        lift=lift,
        coefficients=[CoefficientOut(**c._asdict()) for c in vehicle.coefficients],
    )


def _description(name: str) -> str:
    doc = VEHICLE_PRESETS[name].__doc__ or ""
    return " ".join(doc.split())


@router.get("", response_model=list[VehicleOut], summary="The vehicle presets")
def list_vehicles() -> list[VehicleOut]:
    return [vehicle_out(make(), _description(name)) for name, make in VEHICLE_PRESETS.items()]


@router.get(
    "/{name}",
    response_model=VehicleOut,
    summary="One vehicle preset",
    responses=NOT_FOUND_RESPONSES,
)
def get_vehicle(name: str) -> VehicleOut:
    if name not in VEHICLE_PRESETS:
        known = ", ".join(sorted(VEHICLE_PRESETS))
        raise NotFound(f"no vehicle preset {name!r} (known: {known})", field="path.name")
    return vehicle_out(VEHICLE_PRESETS[name](), _description(name))
