"""``GET /v1/actuator-sets``: the actuator presets, as they act on a vehicle preset."""

from __future__ import annotations

import inspect
from typing import Annotated

from fastapi import APIRouter, Query

from models import actuators as act
from models import remus100 as remus
from models.vehicle import VEHICLE_PRESETS
from service.errors import NOT_FOUND_RESPONSES, NotFound
from service.schemas.common import ActuatorSpec, CoordinateActuators, PresetActuators
from service.schemas.presets import ActuatorSetOut, InputOut
from service.usecases.convert import to_actuators, to_vehicle

router = APIRouter(prefix="/v1/actuator-sets", tags=["presets"])

_DESCRIPTIONS = {
    "coordinates": "the paper's coordinate inputs I_1^-1..I_6^-1 (Def. 4): a unit force "
    "along or torque about each body axis; ask for a subset with 'coordinates'",
    "torpedo-surge-pitch-yaw": "paper T1, T2, T3 (Section 6, first scenario): propeller "
    "with pitch and yaw fins",
    "torpedo-surge-roll-pitch-yaw": "paper T1..T4 (Section 6, second scenario): propeller "
    "with roll, pitch and yaw fins",
    "torpedo-surge-rudder": "paper T1, T5 (the survey mission): propeller and a rudder force "
    "at the tail",
    "remus100-fins": "physical REMUS 100 (Prestero 2001): propeller (rad/s inside, rpm at the "
    "API), rudder and stern-plane pairs (rad inside, degrees at the API); their force depends "
    "on the state, the fields shown are linearised on the straight run at 1500 rpm",
    "remus100-no-rudder": "remus100-fins with the rudder removed (a failure)",
    "remus100-rudder-jammed": "remus100-fins with the rudder jammed at rudder_jammed_deg: a "
    "constant deflection, a disturbance growing with u|u|",
}
PRESETS = (*act.ACTUATOR_PRESETS, *remus.PHYSICAL_PRESETS)


def _parameters(name: str) -> dict[str, float]:
    if name == "coordinates" or name in ("remus100-fins", "remus100-no-rudder"):
        return {}
    if name == "remus100-rudder-jammed":
        signature = inspect.signature(remus.remus100_actuators)
        return {"rudder_jammed_deg": float(signature.parameters["rudder_jammed_deg"].default)}
    return _defaults()


def _defaults() -> dict[str, float]:
    signature = inspect.signature(act.torpedo_wrenches)
    return {k: float(p.default) for k, p in signature.parameters.items()}


def _spec(name: str) -> ActuatorSpec:
    if name == "coordinates":
        return CoordinateActuators.model_validate({"coordinates": [1, 2, 3, 4, 5, 6]})
    return PresetActuators.model_validate({"preset": name})


def actuator_set_out(name: str, vehicle_name: str) -> ActuatorSetOut:
    vehicle = to_vehicle(vehicle_name)
    spec = _spec(name)
    actuators = to_actuators(spec, vehicle)
    inputs = [
        InputOut(
            name=actuators.names[a],
            unit=actuators.units[a],
            field=[float(v) for v in actuators.fields[:, a]],
            wrench=[float(v) for v in vehicle.metric @ actuators.fields[:, a]],
            max_control=(
                float(actuators.max_controls[a])
                if actuators.max_controls[a] < float("inf")
                else None
            ),
        )
        for a in range(actuators.size)
    ]
    return ActuatorSetOut(
        name=name,
        description=_DESCRIPTIONS.get(name, ""),
        vehicle=vehicle_name,
        spec=spec,
        parameters=_parameters(name),
        inputs=inputs,
    )


VehicleName = Annotated[
    str,
    Query(description="vehicle preset the fields are computed for", examples=["remus100-paper"]),
]


def _check_vehicle(vehicle: str) -> None:
    if vehicle not in VEHICLE_PRESETS:
        known = ", ".join(sorted(VEHICLE_PRESETS))
        raise NotFound(f"no vehicle preset {vehicle!r} (known: {known})", field="query.vehicle")


@router.get(
    "",
    response_model=list[ActuatorSetOut],
    summary="The actuator presets, with their input fields for a vehicle",
    responses=NOT_FOUND_RESPONSES,
)
def list_actuator_sets(vehicle: VehicleName = "remus100-paper") -> list[ActuatorSetOut]:
    _check_vehicle(vehicle)
    return [actuator_set_out(name, vehicle) for name in PRESETS]


@router.get(
    "/{name}",
    response_model=ActuatorSetOut,
    summary="One actuator preset",
    responses=NOT_FOUND_RESPONSES,
)
def get_actuator_set(name: str, vehicle: VehicleName = "remus100-paper") -> ActuatorSetOut:
    _check_vehicle(vehicle)
    if name not in PRESETS:
        known = ", ".join(PRESETS)
        raise NotFound(f"no actuator preset {name!r} (known: {known})", field="path.name")
    return actuator_set_out(name, vehicle)
