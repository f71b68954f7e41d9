"""``GET /v1/vehicles``: the vehicle presets, with their parameters."""

from __future__ import annotations

import functools
import math
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query
from starlette.concurrency import run_in_threadpool

from models.physical_actuators import DEG_PER_RAD, PhysicalActuatorSet
from models.trims import envelope
from models.vehicle import VEHICLE_PRESETS, Vehicle
from service.errors import NOT_FOUND_RESPONSES, PROBLEM_RESPONSES, NotFound
from service.schemas.common import PresetActuators, VehiclePresetWithParameters
from service.schemas.presets import CoefficientOut, LiftEntryOut, VehicleOut
from service.schemas.trims import EnvelopeOut, EnvelopePointOut
from service.usecases.convert import DomainError, to_vehicle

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


ENVELOPE_RPM_STEP = 50.0  # the envelope's grid, from 500 rpm to the usable maximum


def _finite(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


@functools.lru_cache(maxsize=32)
def _envelope(
    name: str, actuators: str, control_margin: float, net_buoyancy_n: float | None
) -> EnvelopeOut:
    """The envelope (cached: it costs a few hundred trims, and it is a pure function of
    its arguments)."""
    from service.usecases.trims import physical_model

    spec = (
        name
        if net_buoyancy_n is None
        else VehiclePresetWithParameters.model_validate(
            {"preset": name, "parameters": {"net_buoyancy_n": net_buoyancy_n}}
        )
    )
    try:
        preset = PresetActuators.model_validate({"preset": actuators})
    except ValueError as exc:
        raise DomainError("query.actuators", f"unknown actuator preset {actuators!r}") from exc
    try:
        model = physical_model(to_vehicle(spec), preset)
    except DomainError as exc:
        field = {"vehicle": "path.name", "actuators": "query.actuators"}.get(exc.field, exc.field)
        if field.startswith("vehicle.parameters"):
            field = "query.net_buoyancy_n"
        raise DomainError(field, exc.reason) from exc
    assert isinstance(model.actuators, PhysicalActuatorSet)
    top = model.actuators.propellers[0].max_rpm * (1.0 - control_margin)
    rpms = np.arange(500.0, top + 1e-9, ENVELOPE_RPM_STEP)
    points = []
    for p in envelope(model, [float(r) for r in rpms], control_margin):
        points.append(
            EnvelopePointOut(
                rpm=p.rpm,
                level_speed_mps=float(np.linalg.norm(p.level.state[7:10]))
                if p.level.status == "trimmed"
                else None,
                level_status="trimmed" if p.level.status == "trimmed" else "infeasible",
                least_radius_starboard_m=None if p.starboard is None else p.starboard.radius_m,
                least_radius_port_m=None if p.port is None else p.port.radius_m,
                max_turn_rate_starboard_deg_s=None
                if p.starboard is None
                else p.starboard.turn_rate_rad_s * DEG_PER_RAD,
                max_turn_rate_port_deg_s=None
                if p.port is None
                else p.port.turn_rate_rad_s * DEG_PER_RAD,
                max_dive_rate_mps=_finite(None if p.dive is None else p.dive.depth_rate_mps),
                max_climb_rate_mps=_finite(None if p.climb is None else -p.climb.depth_rate_mps),
                note=p.note,
            )
        )
    return EnvelopeOut(
        vehicle=name,
        actuators=actuators,
        control_margin=control_margin,
        net_buoyancy_n=net_buoyancy_n,
        points=points,
    )


@router.get(
    "/{name}/envelope",
    response_model=EnvelopeOut,
    summary="The trims' range against rpm: least turn radius, steepest dive and climb",
    description="For each rpm from 500 to the propeller's bound less the control margin "
    "(50 rpm apart): the level straight run, the tightest level turn to either side and "
    "the steepest straight dive and climb whose commands all stay within (1 - "
    "control_margin) of their bounds (default 0.1, the refinements' default).  Physical "
    "vehicles and actuator presets only.",
    responses={**NOT_FOUND_RESPONSES, **PROBLEM_RESPONSES},
)
async def get_envelope(
    name: str,
    actuators: Annotated[
        str, Query(description="a physical actuator preset", examples=["remus100-fins"])
    ] = "remus100-fins",
    control_margin: Annotated[
        float, Query(ge=0.0, lt=0.9, allow_inf_nan=False, description="share of each bound kept")
    ] = 0.1,
    net_buoyancy_n: Annotated[
        float | None,
        Query(ge=-50.0, le=50.0, allow_inf_nan=False, description="remus100's ballast (N)"),
    ] = None,
) -> EnvelopeOut:
    if name not in VEHICLE_PRESETS:
        known = ", ".join(sorted(VEHICLE_PRESETS))
        raise NotFound(f"no vehicle preset {name!r} (known: {known})", field="path.name")
    return await run_in_threadpool(_envelope, name, actuators, control_margin, net_buoyancy_n)
