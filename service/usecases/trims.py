"""The trim use-case (``POST /v1/trims``): one relative equilibrium of the full model
(:mod:`models.trims`).

An infeasible trim (a command beyond its bound, no solution) is a response with
``status`` ``infeasible`` and the reason: the request was well formed and the answer
is about the vehicle.  A request that names no trim (a reduced vehicle or non-physical
actuators, an rpm beyond the propeller's bound, a rudder for a set without one, an
ideal fluid) is a :class:`DomainError` naming the field.
"""

from __future__ import annotations

import math

import numpy as np

from models.dynamics import DynamicsModel
from models.physical_actuators import DEG_PER_RAD, PhysicalActuatorSet
from models.trims import TrimSolution, solve_trim
from models.vehicle import Vehicle
from service.schemas.common import ActuatorSpec, Fluid
from service.schemas.trims import CommandOut, TrimRequest, TrimResponse
from service.usecases.convert import DomainError, to_actuators, to_vehicle


def physical_model(vehicle: Vehicle, spec: ActuatorSpec, fluid: Fluid = "viscous") -> DynamicsModel:
    """The vehicle and a physical actuator set, or a :class:`DomainError` naming the
    field that rules a trim out."""
    if fluid != "viscous":
        raise DomainError("fluid", "an ideal fluid has no drag to balance the thrust: no trim")
    if not vehicle.has_lift:
        raise DomainError(
            "vehicle",
            f"{vehicle.name!r} is a reduced model (no lift, no fin forces): trims are of a "
            "physical vehicle (remus100)",
        )
    actuators = to_actuators(spec, vehicle)
    if not isinstance(actuators, PhysicalActuatorSet):
        raise DomainError(
            "actuators", "trims need physical actuators (remus100-fins, or a physical list)"
        )
    return DynamicsModel(vehicle, actuators)


def trim_out(trim: TrimSolution) -> TrimResponse:
    radius = trim.radius_m
    return TrimResponse(
        status="trimmed" if trim.status == "trimmed" else "infeasible",
        reason=trim.reason,
        velocity=[float(v) for v in trim.state[7:13]],
        velocity_ned_mps=[float(v) for v in trim.velocity_ned_mps],
        euler_deg=[float(np.degrees(a)) for a in trim.euler_rad],
        commands=[
            CommandOut(
                name=m.name,
                unit=m.unit,
                value=m.value,
                bound=m.bound,
                margin=m.margin,
                margin_fraction=m.fraction,
                given=m.given,
            )
            for m in trim.margins
        ],
        turn_rate_deg_s=trim.turn_rate_rad_s * DEG_PER_RAD,
        depth_rate_mps=trim.depth_rate_mps,
        radius_m=radius if math.isfinite(radius) else None,
        speed_mps=float(np.linalg.norm(trim.state[7:10])),
        eigenvalues=[[float(e.real), float(e.imag)] for e in trim.eigenvalues],
        residual=trim.residual,
        state=[float(v) for v in trim.state],
    )


def run(body: TrimRequest) -> TrimResponse:
    """The trim of a request (:class:`DomainError` for one that names no trim)."""
    vehicle = to_vehicle(body.vehicle)
    model = physical_model(vehicle, body.actuators, body.fluid)
    actuators = model.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    propellers = actuators.propellers
    if len(propellers) != 1:
        raise DomainError(
            "actuators", f"a trim holds one propeller at its rpm; the set has {len(propellers)}"
        )
    if body.rpm > propellers[0].max_rpm:
        raise DomainError(
            "rpm", f"{body.rpm:g} rpm is beyond the propeller's max_rpm {propellers[0].max_rpm:g}"
        )
    trim = solve_trim(
        model,
        body.rpm,
        turn_rate_rad_s=None
        if body.turn_rate_deg_s is None
        else body.turn_rate_deg_s / DEG_PER_RAD,
        rudder_rad=None if body.rudder_deg is None else body.rudder_deg / DEG_PER_RAD,
        depth_rate_mps=body.depth_rate_mps,
    )
    return trim_out(trim)
