"""The model's uncertainty as a box of scalings, its corners, and the model errors they
stand for (issue 33).

No vehicle's drag is known to 10 %, nor its added mass: a plan is verified over a box of
models around the nominal one, not at one point.  A point of the box scales

* the drag: every quadratic drag coefficient, the diagonal ``D`` and the cross drag
  (``Vehicle.drag_coupling``), by ``drag`` (the force ``-drag D xi|xi|``);
* the translational inertia with its added mass: the metric's translational block
  ``G[:3, :3]`` (mass plus added mass, kg) by ``inertia``; where the box also has
  ``added_mass_scale``, ``inertia`` scales the rigid body's mass ``m I`` alone and
  ``added_mass`` the whole added-mass part of the metric
  (:func:`added_mass_part`).

The actuators are the nominal ones: a constant input field stays an acceleration per
unit of control, as the model-error case has always flown it (and as an independent
flight of the paper's equations with a scaled metric and the same fields does), a
physical actuator's force (propeller, fins) stays the force of its state.

The box ``[lo, hi]`` per scale, shrunk or grown about the nominal model by a fraction
``f``, is ``[1 - f (1 - lo), 1 + f (hi - 1)]``: ``f = 1`` the requested box, ``f = 0``
the nominal model alone.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from models.vehicle import ModelError, Vehicle

Array = NDArray[np.float64]

# the largest fraction of the requested box a margin is searched to: twice the
# requested box (drag x0.5 to x1.6 by default) is far beyond what any coefficient table
# disagrees by, and a larger box could leave the models where they are valid (a drag
# of zero, an inertia of zero)
MAX_FRACTION = 2.0
# the margin's resolution (of the fraction): "to 2 %" of the requested box
MARGIN_RESOLUTION = 0.02
# the perturbation's parameters per flight: the perturbed metric's inverse, the
# metric's change and the quadratic drag's change (6 x 6 each, column-major)
PERTURBATION_SIZE = 108

Interval = tuple[float, float]


def _interval(value: Sequence[float], name: str, *, low: float) -> Interval:
    try:
        pair = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ModelError(name, "must be two numbers [lo, hi]") from error
    if pair.shape != (2,):
        raise ModelError(name, "must be two numbers [lo, hi]")
    lo, hi = float(pair[0]), float(pair[1])
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ModelError(name, "must be finite")
    if not lo <= 1.0 <= hi:
        raise ModelError(name, f"must hold the nominal model: lo <= 1 <= hi (got [{lo}, {hi}])")
    if lo < low:
        raise ModelError(name, f"lo must be at least {low:g}")
    return (lo, hi)


@dataclass(frozen=True)
class BoxPoint:
    """One model of the box: the scales of the drag, of the translational inertia (with
    its added mass, or the rigid body's mass alone where ``added_mass`` is given) and of
    the added mass (dimensionless)."""

    drag: float
    inertia: float
    added_mass: float | None = None

    @property
    def name(self) -> str:
        """The case's name, e.g. ``box_drag_0.75_inertia_1.08``."""
        text = f"box_drag_{self.drag:.4g}_inertia_{self.inertia:.4g}"
        return text if self.added_mass is None else text + f"_added_mass_{self.added_mass:.4g}"


@dataclass(frozen=True)
class UncertaintyBox:
    """The box of models a plan's verification flies (``[lo, hi]`` scales about the
    nominal model, ``lo <= 1 <= hi``): ``drag_scale`` (default ``[0.75, 1.3]``),
    ``inertia_scale`` (default ``[0.92, 1.08]``) and, for a model whose added mass is
    given apart from its rigid body (the physical REMUS 100), ``added_mass_scale``
    (``None``: the inertia scale covers both)."""

    drag_scale: Interval = (0.75, 1.3)
    inertia_scale: Interval = (0.92, 1.08)
    added_mass_scale: Interval | None = None

    def __post_init__(self) -> None:
        # the drag may vanish (the ideal fluid is a model); an inertia may not
        object.__setattr__(
            self, "drag_scale", _interval(self.drag_scale, "tracking.uncertainty.drag_scale", low=0)
        )
        object.__setattr__(
            self,
            "inertia_scale",
            _interval(self.inertia_scale, "tracking.uncertainty.inertia_scale", low=0.1),
        )
        if self.added_mass_scale is not None:
            object.__setattr__(
                self,
                "added_mass_scale",
                _interval(self.added_mass_scale, "tracking.uncertainty.added_mass_scale", low=0.1),
            )

    def _scales(self) -> list[Interval]:
        out = [self.drag_scale, self.inertia_scale]
        return out if self.added_mass_scale is None else [*out, self.added_mass_scale]

    def scaled(self, fraction: float) -> UncertaintyBox:
        """The box shrunk (``fraction < 1``) or grown about the nominal model."""
        f = float(fraction)

        def scale(iv: Interval) -> Interval:
            return (1.0 - f * (1.0 - iv[0]), 1.0 + f * (iv[1] - 1.0))

        am = None if self.added_mass_scale is None else scale(self.added_mass_scale)
        return UncertaintyBox(scale(self.drag_scale), scale(self.inertia_scale), am)

    def largest_fraction(self) -> float:
        """The largest fraction the box may be grown by (at most :data:`MAX_FRACTION`),
        keeping the drag at or above zero and the inertias above a tenth."""
        limit = MAX_FRACTION
        for (lo, _), floor in zip(self._scales(), (0.0, 0.1, 0.1), strict=False):
            if lo < 1.0:
                limit = min(limit, (1.0 - floor) / (1.0 - lo))
        return limit

    def corners(self) -> tuple[BoxPoint, ...]:
        """Its corners: 4, or 8 with ``added_mass_scale``."""
        points = itertools.product(*self._scales())
        return tuple(BoxPoint(*p) for p in points)

    def centre(self) -> BoxPoint:
        mids = [0.5 * (lo + hi) for lo, hi in self._scales()]
        return BoxPoint(*mids)


@dataclass(frozen=True)
class BoxTolerance:
    """Where a model of the box must end 2 s after the reference (the settling time):
    within ``position_m`` (m) and ``attitude_rad`` (rad) of the goal."""

    position_m: float = 0.5
    attitude_rad: float = float(np.deg2rad(5.0))

    def __post_init__(self) -> None:
        for name in ("position_m", "attitude_rad"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ModelError(
                    f"tracking.box_tolerance.{name}", "must be a positive finite number"
                )


@dataclass(frozen=True)
class Margin:
    """The largest box about the nominal model (the requested one times ``fraction``)
    whose every corner was flown and ended within the box tolerance, found by
    bisection to :data:`MARGIN_RESOLUTION`; ``box`` is that box (its scales),
    ``at_limit``: the search stopped at :meth:`UncertaintyBox.largest_fraction` (the
    margin is at least this); ``flights``: the closed-loop flights the search took
    beyond the box's own cases; ``limiting``: the corner that failed just beyond the
    margin (``None`` at the limit)."""

    fraction: float
    box: UncertaintyBox
    at_limit: bool
    flights: int
    limiting: BoxPoint | None = None


def added_mass_part(vehicle: Vehicle) -> Array:
    """The added-mass part of the metric (6x6): ``G`` less the rigid body's ``m I`` in
    the translational block, where the vehicle carries no split of its own (the paper's
    metric has the mass in its translational entries and only added inertias in the
    rotational ones, eq. 42)."""
    own = getattr(vehicle, "added_mass", None)
    if own is not None:
        return np.asarray(own, dtype=float)
    added = np.array(vehicle.metric, dtype=float)
    added[:3, :3] -= vehicle.mass_kg * np.eye(3)
    return added


def scaled_metric_and_drag(vehicle: Vehicle, point: BoxPoint) -> tuple[Array, Array, Array]:
    """The metric (6x6), the diagonal drag (6,) and the cross drag (6x6) of ``point``."""
    G = np.array(vehicle.metric, dtype=float)
    if point.added_mass is None:
        G[:3, :3] *= point.inertia
    else:
        G[:3, :3] += (point.inertia - 1.0) * vehicle.mass_kg * np.eye(3)
        G += (point.added_mass - 1.0) * added_mass_part(vehicle)
    drag = np.asarray(vehicle.drag, dtype=float) * point.drag
    coupling = np.asarray(vehicle.drag_coupling, dtype=float) * point.drag
    return G, drag, coupling


def scaled_vehicle(vehicle: Vehicle, point: BoxPoint) -> Vehicle:
    """The vehicle at ``point`` of the box (a model error, as a vehicle of its own)."""
    G, drag, coupling = scaled_metric_and_drag(vehicle, point)
    return dataclasses.replace(vehicle, metric=0.5 * (G + G.T), drag=drag, drag_coupling=coupling)


def perturbation(vehicle: Vehicle, metric: Array, drag: Array, coupling: Array) -> Array:
    """The parameters (:data:`PERTURBATION_SIZE`) with which the closed loop's
    right-hand side of ``vehicle`` flies another metric and quadratic drag
    (:func:`tracking.closed_loop._perturbed_rate`): ``inv(metric)``, ``metric - G``
    and ``(diag(drag) + coupling) - (diag(D) + C)``, each 6x6 in column-major order."""
    G = np.asarray(metric, dtype=float)
    G = 0.5 * (G + G.T)
    dD = (np.diag(drag) + np.asarray(coupling, dtype=float)) - (
        np.diag(np.asarray(vehicle.drag, dtype=float)) + np.asarray(vehicle.drag_coupling)
    )
    parts = [np.linalg.inv(G), G - np.asarray(vehicle.metric, dtype=float), dD]
    return np.concatenate([p.ravel(order="F") for p in parts])


def point_perturbation(vehicle: Vehicle, point: BoxPoint) -> Array:
    """:func:`perturbation` of ``point``."""
    return perturbation(vehicle, *scaled_metric_and_drag(vehicle, point))
