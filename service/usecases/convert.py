"""The schema-to-library conversions every use-case shares (``service.usecases``).

:func:`to_plant` turns a request's vehicle, actuators, fluid and current into the
library's :class:`models.plant.Plant`; :func:`to_vehicle`, :func:`to_actuators` and
:func:`to_pose` convert their parts.  Every domain problem becomes a
:class:`DomainError` naming the request field and the reason; the CLI prints it and
the HTTP API answers it as problem+json.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models import actuators as act
from models import remus100 as remus
from models.errors import ModelError
from models.physical_actuators import PhysicalActuator, physical_actuator_set
from models.plant import Plant
from models.se3 import (
    euler_zyx_to_rotation,
    normalize_quaternion,
    quaternion_to_rotation,
    se3_from_parts,
)
from models.vehicle import Vehicle, diagonal_vehicle, vehicle_preset
from service.schemas.common import (
    ActuatorSpec,
    CoordinateActuators,
    FieldActuators,
    Fluid,
    PhysicalActuators,
    PhysicalActuatorSpec,
    PoseSpec,
    PresetActuators,
    VehicleParameters,
    VehiclePresetWithParameters,
    VehicleSpec,
)
from service.schemas.refinements import RefineSolveSpec
from service.schemas.tracking import TrackingSpec

if TYPE_CHECKING:
    from ocp.options import RefineOptions

Array = NDArray[np.float64]


# A request that is well formed but cannot be served: ``field`` and ``reason`` (the
# one field-error type, models.errors; the service's name for it).
DomainError = ModelError


class PlantRequest(Protocol):
    """What :func:`to_plant` reads of a request (``fluid`` and ``current_ned_mps``, when
    the request has them)."""

    @property
    def vehicle(self) -> VehicleSpec: ...

    @property
    def actuators(self) -> ActuatorSpec: ...


def to_plant(
    request: PlantRequest, *, current: Sequence[float] | None = None, root: str = ""
) -> Plant:
    """The request's :class:`Plant`: its vehicle, actuators, fluid (viscous if the
    request names none) and current (NED, m/s; ``current`` in its place when given, a
    zero current if the request has none).  A bad current is named under ``root``
    (e.g. ``"refine"``: the refinement's own current)."""
    vehicle = to_vehicle(request.vehicle)
    # the input fields depend on the metric only, the same in either fluid
    actuators = to_actuators(request.actuators, vehicle)
    fluid: Fluid = getattr(request, "fluid", "viscous")
    if current is None:
        current = getattr(request, "current_ned_mps", (0.0, 0.0, 0.0))
    try:
        return Plant(vehicle, actuators, fluid, np.asarray(current, dtype=float))
    except ModelError as exc:
        raise exc.under(root) from exc


def to_vehicle(spec: VehicleSpec) -> Vehicle:
    """A preset name or parameters to a :class:`Vehicle`."""
    try:
        if isinstance(spec, str):
            return vehicle_preset(spec)
        if isinstance(spec, VehiclePresetWithParameters):
            return _preset_with_parameters(spec)
        return _vehicle_from_parameters(spec)
    except ModelError as exc:
        raise exc.under("vehicle") from exc


def _preset_with_parameters(spec: VehiclePresetWithParameters) -> Vehicle:
    parameters = spec.parameters.given()
    if spec.preset == "remus100":
        return remus.remus100_vehicle(**parameters)
    if parameters:
        raise ModelError("vehicle.parameters", f"the preset {spec.preset!r} takes no parameters")
    return vehicle_preset(spec.preset)


def _vehicle_from_parameters(p: VehicleParameters) -> Vehicle:
    metric = np.asarray(p.metric, dtype=float)
    if metric.ndim == 1:
        return diagonal_vehicle(
            p.name,
            p.mass_kg,
            metric,
            p.drag,
            weight_n=p.weight_n,
            buoyancy_n=p.buoyancy_n,
            cg_m=p.cg_m,
            cb_m=p.cb_m,
        )
    weight = p.mass_kg * 9.81 if p.weight_n is None else p.weight_n
    return Vehicle(
        name=p.name,
        mass_kg=p.mass_kg,
        metric=metric,
        drag=np.asarray(p.drag, dtype=float),
        weight_n=weight,
        buoyancy_n=weight if p.buoyancy_n is None else p.buoyancy_n,
        cg_m=np.asarray(p.cg_m, dtype=float),
        cb_m=np.asarray(p.cb_m, dtype=float),
    )


def _physical_part(p: PhysicalActuatorSpec, index: int) -> PhysicalActuator:
    """One :class:`PhysicalActuatorSpec` to its model (REMUS 100 coefficients)."""
    field = f"actuators.physical[{index}]"
    name = p.name or p.kind
    fin_only = ("max_deflection_deg", "max_rate_deg_s", "jammed_deg")
    thruster_only = ("position_m", "direction", "max_force_n")
    propeller_only = ("max_rpm", "max_rate_rpm_per_s")
    allowed = {"propeller": propeller_only, "rudder": fin_only, "stern_planes": fin_only,
               "thruster": thruster_only}[p.kind]  # fmt: skip
    for key in (*fin_only, *thruster_only, *propeller_only):
        if getattr(p, key) is not None and key not in allowed:
            raise DomainError(f"{field}.{key}", f"does not apply to a {p.kind}")
    if p.kind == "propeller":
        limits = {"max_rpm": p.max_rpm, "max_rate_rpm_per_s": p.max_rate_rpm_per_s}
        return remus.propeller(name=name, **{k: v for k, v in limits.items() if v is not None})  # type: ignore[arg-type]
    if p.kind in ("rudder", "stern_planes"):
        make = remus.rudder if p.kind == "rudder" else remus.stern_planes
        limits = {
            "max_deflection_deg": p.max_deflection_deg,
            "max_rate_deg_s": p.max_rate_deg_s,
            "jammed_deg": p.jammed_deg,
        }
        fin = make(**{k: v for k, v in limits.items() if v is not None})
        return dataclasses.replace(fin, name=name)
    if p.position_m is None or p.direction is None:
        raise DomainError(f"{field}.position_m", "a thruster needs position_m and direction")
    return act.Thruster(
        name,
        (p.position_m[0], p.position_m[1], p.position_m[2]),
        (p.direction[0], p.direction[1], p.direction[2]),
        np.inf if p.max_force_n is None else p.max_force_n,
    )


def _physical_set(spec: PresetActuators | PhysicalActuators, vehicle: Vehicle) -> act.ActuatorSet:
    if spec.names is not None or spec.max_controls is not None:
        field = "names" if spec.names is not None else "max_controls"
        raise DomainError(
            f"actuators.{field}", "physical actuators take names and limits in their entries"
        )
    if isinstance(spec, PresetActuators):
        parameters = spec.parameters.given()
        unknown = set(parameters) - {"rudder_jammed_deg"}
        if unknown:
            raise DomainError("actuators.parameters", f"unknown parameter(s) {sorted(unknown)}")
        return remus.remus100_actuators(spec.preset, vehicle, **parameters)
    parts = [_physical_part(p, i) for i, p in enumerate(spec.physical)]
    return physical_actuator_set(vehicle, parts, reference_speed_mps=remus.nominal_speed_mps())


def to_actuators(spec: ActuatorSpec, vehicle: Vehicle) -> act.ActuatorSet:
    """An :class:`ActuatorSpec` to an :class:`ActuatorSet` for ``vehicle``."""
    try:
        if isinstance(spec, PhysicalActuators) or (
            isinstance(spec, PresetActuators) and spec.preset in remus.PHYSICAL_PRESETS
        ):
            return _physical_set(spec, vehicle)
        if isinstance(spec, PresetActuators):
            result = act.torpedo_inputs(vehicle, spec.preset, **spec.parameters.given())
        elif isinstance(spec, CoordinateActuators):
            result = act.coordinate_inputs(vehicle, spec.coordinates)
        elif isinstance(spec, FieldActuators):
            result = act.from_fields(np.asarray(spec.fields, dtype=float).T)
        else:
            result = act.from_thrusters(
                vehicle,
                [
                    act.Thruster(
                        t.name,
                        (t.position_m[0], t.position_m[1], t.position_m[2]),
                        (t.direction[0], t.direction[1], t.direction[2]),
                        np.inf if t.max_force_n is None else t.max_force_n,
                    )
                    for t in spec.thrusters
                ],
            )
        names = result.names if spec.names is None else tuple(spec.names)
        if len(names) != result.size:
            raise ModelError("actuators.names", f"need {result.size} names, got {len(names)}")
        bounds = result.max_controls if spec.max_controls is None else spec.max_controls
        return act.ActuatorSet(result.fields, names, result.units, np.asarray(bounds, float))
    except ModelError as exc:
        raise exc.under("actuators") from exc


def constant_fields(actuators: act.ActuatorSet, vehicle: Vehicle) -> act.ActuatorSet:
    """The set, if its input fields are constant and the vehicle has no lift; physical
    actuators (their force depends on the state) are refused with the reason
    (docs/paper-notes.md, section 12), and so is a physical vehicle: the decoupling
    analysis and the planner hold drag but not the lift tensor."""
    if vehicle.has_lift:
        raise DomainError(
            "vehicle",
            f"{vehicle.name!r} has body and fin lift, which the decoupling analysis and the "
            "kinematic planner do not hold: analyse and plan on the reduced model "
            "(remus100-paper-inertia), refine on this one (POST /v1/refinements)",
        )
    if actuators.is_physical:
        raise DomainError(
            "actuators",
            "physical actuators (fins, propeller) have no kinematic plan or decoupling "
            "analysis: their fields vanish at rest, so no rest-to-rest turn exists; refine "
            "instead (POST /v1/refinements with refine.trim_rpm: trim to trim, flown forward; "
            "rest to rest, the refinement starts from the reduced model's kinematic plan)",
        )
    return actuators


def check_refine_options(spec: RefineSolveSpec) -> None:
    """:class:`DomainError` for a relation between options the schema cannot state."""
    problem = spec.relation_problem()
    if problem is not None:
        raise DomainError(*problem)


def to_pose(spec: PoseSpec, field: str) -> Array:
    """A :class:`PoseSpec` to a 4x4 configuration (identity attitude if none given)."""
    try:
        if spec.quaternion is not None:
            R = quaternion_to_rotation(normalize_quaternion(spec.quaternion))
        elif spec.euler_deg is not None:
            roll, pitch, yaw = np.radians(spec.euler_deg)
            R = euler_zyx_to_rotation(roll, pitch, yaw)
        else:
            R = np.eye(3)
    except ValueError as exc:
        raise DomainError(f"{field}.quaternion", str(exc)) from exc
    return se3_from_parts(R, np.asarray(spec.position, dtype=float))


def rows(matrix: ArrayLike) -> list[list[float]]:
    """A matrix as JSON rows of Python floats (numpy's ``tolist``: the same values as
    ``float`` of each entry, at a tenth of the cost of a Python loop on a plan's
    samples)."""
    return np.atleast_2d(np.asarray(matrix, dtype=float)).tolist()  # type: ignore[no-any-return]


def to_refine_options(
    spec: RefineSolveSpec, *, sample_dt_s: float, tracking: TrackingSpec | None
) -> RefineOptions:
    """The library's solve options of a refinement (or a survey's refined turns):
    transcription size, solver and its limits from ``spec``, the dense trajectory's
    spacing ``sample_dt_s`` (s), the tracking options from ``tracking``."""
    # imported here: the ocp package loads the transcription (casadi), which only the
    # use-cases that refine need
    from ocp.options import RefineOptions
    from service.usecases.tracking_io import tracking_options

    return RefineOptions(
        intervals=spec.intervals,
        degree=spec.degree,
        scheme=spec.scheme,
        solver=spec.solver,
        tolerance=spec.tolerance,
        max_iterations=spec.max_iterations,
        max_cpu_s=spec.max_cpu_s,
        sample_dt_s=sample_dt_s,
        tracking=tracking_options(tracking),
    )
