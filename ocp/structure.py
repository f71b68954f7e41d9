"""What fixes an NLP's structure: fingerprints of the vehicle and the actuators, the
shape of the transcription (:class:`NLPStructure`), and the key of the NLP cache
(everything else of a request is a parameter value)."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.actuators import ActuatorSet
from models.vehicle import Vehicle
from ocp.options import RefineOptions, Scheme
from ocp.problem import ObjectiveKind, RefinementProblem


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


@dataclass(frozen=True)
class NLPStructure:
    """The shape of a transcription besides its dynamics: what decides which variables,
    constraints and objective terms :class:`ocp.nlp.CollocationNLP` declares.

    Attributes
    ----------
    intervals : int
        N, the number of collocation intervals.
    degree : int
        Collocation points per interval.
    scheme : {"radau", "legendre"}
    objective_kind : {"energy", "time", "weighted"}
    free_horizon : bool
        The horizon ``T`` (s) is a decision variable (copied at every stage).
    rate_limited : bool
        Control rates are bounded (the previous control is carried as a state).
    depth_limited, speed_limited : bool
        A depth band (m, NED) or a speed limit (m/s) is enforced at the grid and
        collocation points.
    keep_in_planes : int
        Half-planes of the horizontal keep-in region (0: none).
    """

    intervals: int
    degree: int
    scheme: Scheme
    objective_kind: ObjectiveKind
    free_horizon: bool
    rate_limited: bool
    depth_limited: bool = False
    speed_limited: bool = False
    keep_in_planes: int = 0

    @classmethod
    def of(cls, problem: RefinementProblem, options: RefineOptions) -> NLPStructure:
        """The structure a problem and its options call for."""
        limits = problem.limits
        return cls(
            intervals=options.intervals,
            degree=options.degree,
            scheme=options.scheme,
            objective_kind=problem.objective.kind,
            free_horizon=not problem.horizon.is_fixed,
            rate_limited=problem.has_rate_limits,
            depth_limited=limits.depth_band_m is not None,
            speed_limited=limits.max_speed_mps is not None,
            keep_in_planes=0 if limits.keep_in is None else len(limits.keep_in),
        )


def structure_key(problem: RefinementProblem, options: RefineOptions) -> tuple[Hashable, ...]:
    """What fixes the NLP's structure; everything else is a parameter value.  The
    vehicle is the plant's model vehicle (the one whose dynamics the NLP holds), so an
    ideal-fluid plant and the same vehicle stripped of drag in the viscous fluid share
    an NLP, as they share the dynamics."""
    return (
        vehicle_fingerprint(problem.vehicle),
        actuators_fingerprint(problem.actuators),
        *dataclasses.astuple(NLPStructure.of(problem, options)),
    )


__all__ = ["NLPStructure", "actuators_fingerprint", "structure_key", "vehicle_fingerprint"]
