"""What fixes an NLP's structure: fingerprints of the vehicle and the actuators, and
the key of the NLP cache (everything else of a request is a parameter value)."""

from __future__ import annotations

import hashlib
from collections.abc import Hashable
from typing import Any

import numpy as np

from models.actuators import ActuatorSet
from models.vehicle import Vehicle
from ocp.options import RefineOptions
from ocp.problem import RefinementProblem


def _fingerprint(*arrays: Any) -> str:
    digest = hashlib.sha1()
    for a in arrays:
        digest.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
        digest.update(b"|")
    return digest.hexdigest()


def vehicle_fingerprint(vehicle: Vehicle) -> str:
    """Everything of a vehicle that enters the dynamics function."""
    arrays = [
        vehicle.metric,
        vehicle.drag,
        [vehicle.weight_n, vehicle.buoyancy_n],
        vehicle.cg_m,
        vehicle.cb_m,
    ]
    if vehicle.has_lift:
        arrays += [vehicle.drag_coupling, vehicle.lift]
    return _fingerprint(*arrays)


def actuators_fingerprint(actuators: ActuatorSet) -> str:
    """The input fields, and a physical set's actuators (the bounds are parameters,
    not structure)."""
    if actuators.is_physical:
        return _fingerprint(actuators.fields) + hashlib.sha1(actuators.content_key()).hexdigest()
    return _fingerprint(actuators.fields)


def structure_key(problem: RefinementProblem, options: RefineOptions) -> tuple[Hashable, ...]:
    """What fixes the NLP's structure; everything else is a parameter value.  The
    vehicle is the plant's model vehicle (the one whose dynamics the NLP holds), so an
    ideal-fluid plant and the same vehicle stripped of drag in the viscous fluid share
    an NLP, as they share the dynamics."""
    return (
        vehicle_fingerprint(problem.vehicle),
        actuators_fingerprint(problem.actuators),
        options.intervals,
        options.degree,
        options.scheme,
        problem.objective.kind,
        not problem.horizon.is_fixed,
        problem.has_rate_limits,
        problem.limits.depth_band_m is not None,
        problem.limits.max_speed_mps is not None,
        0 if problem.limits.keep_in is None else len(problem.limits.keep_in),
    )


__all__ = ["actuators_fingerprint", "structure_key", "vehicle_fingerprint"]
