"""The refinement problem: what a direct-collocation OCP on the full forced dynamics
is asked to do.

The spec is plain data (frozen dataclasses of numbers and arrays), so it pickles and
can be sent to a worker process.  Frames and units are those of
:mod:`models.dynamics`: states ``x = (b, q, xi)`` with ``b`` NED position (m), ``q``
the attitude quaternion ``(w, x, y, z)`` body to NED, ``xi = (nu, Omega)`` the body
velocity relative to the water (m/s, rad/s); controls in the actuators' units;
currents NED (m/s); times s.

The vehicle, its actuators, the fluid and the current come as one
:class:`models.plant.Plant`.  The restoring forces (``W != B``, ``C_G != C_B``) are part
of the vehicle and so of the dynamics function: nothing is switched on here, they
simply act.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.actuators import ActuatorSet
from models.dynamics import STATE_SIZE, DynamicsModel
from models.errors import ModelError
from models.plant import Plant
from models.se3 import normalize_quaternion
from models.vehicle import Vehicle

Array = NDArray[np.float64]

ObjectiveKind = Literal["energy", "time", "weighted"]
OBJECTIVE_KINDS: tuple[ObjectiveKind, ...] = ("energy", "time", "weighted")


# An invalid refinement problem; ``field`` names the offending entry (the one
# field-error type, models.errors).
ProblemError = ModelError


def _state(value: ArrayLike, name: str) -> Array:
    try:
        x = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ProblemError(name, "must be 13 numbers (b, q, xi)") from exc
    if x.shape != (STATE_SIZE,):
        raise ProblemError(name, f"must be 13 numbers (b, q, xi), got {x.size}")
    if not np.all(np.isfinite(x)):
        raise ProblemError(name, "must be finite")
    try:
        x[3:7] = normalize_quaternion(x[3:7])
    except ValueError as exc:
        raise ProblemError(f"{name}.quaternion", str(exc)) from exc
    x.setflags(write=False)
    return x


@dataclass(frozen=True)
class Objective:
    """``energy``: ``J = int sigma^T W sigma dt`` with ``W = diag(1/scale_a^2)`` (the
    control in units of its scale; the scale is the bound where there is one, else 1);
    for physical actuators (``models.physical_actuators``) the propellers' shaft energy
    ``int 2 pi n Q dt`` in units of the nominal shaft power (s at nominal power), plus
    ``0.01 int sum (delta / delta_max)^2 dt`` for the fins' effort (``ocp.nlp``).
    ``time``: ``J = T`` (s).  ``weighted``: ``J = time_weight * T + energy_weight *
    energy``.  For ``energy`` alone the horizon should be fixed (a free horizon
    drifts to its upper bound, since slower motions cost less)."""

    kind: ObjectiveKind = "energy"
    time_weight: float = 1.0
    energy_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in OBJECTIVE_KINDS:
            raise ProblemError("objective", f"must be one of {', '.join(OBJECTIVE_KINDS)}")
        for name in ("time_weight", "energy_weight"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ProblemError(f"objective.{name}", "must be a finite number >= 0")


@dataclass(frozen=True)
class Horizon:
    """The duration ``T`` (s): fixed (``minimum_s == maximum_s``) or free within
    ``[minimum_s, maximum_s]``; ``guess_s`` starts the solver (default: the midpoint)."""

    minimum_s: float
    maximum_s: float
    guess_s: float | None = None

    def __post_init__(self) -> None:
        lo, hi = self.minimum_s, self.maximum_s
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0 or hi < lo:
            raise ProblemError("horizon_s", "need 0 < minimum <= maximum, both finite")
        if self.guess_s is not None and not lo <= self.guess_s <= hi:
            raise ProblemError("horizon_s", "the guess must lie within the bounds")

    @classmethod
    def fixed(cls, duration_s: float) -> Horizon:
        return cls(duration_s, duration_s)

    @property
    def is_fixed(self) -> bool:
        return self.minimum_s == self.maximum_s

    @property
    def initial_s(self) -> float:
        if self.guess_s is not None:
            return self.guess_s
        return 0.5 * (self.minimum_s + self.maximum_s)


@dataclass(frozen=True)
class PathLimits:
    """Path constraints, enforced at the grid and collocation points.

    ``depth_band_m``: ``(z_min, z_max)`` bounds on the NED depth ``b_z`` (m); ``None``
    for none.  ``max_speed_mps``: bound on the speed through the water ``|nu|`` (m/s).
    ``max_control_rates``: ``|d sigma_a / dt| <= rate_a`` (units per s) between
    consecutive intervals (controls are piecewise constant); ``None`` for none.
    ``control_margin``: the fraction of each bound ``max_controls`` kept for the tracking
    feedback: the refined controls satisfy ``|sigma_a| <= (1 - control_margin)
    max_controls_a``, while the closed loop clips at ``max_controls`` itself.  An optimum
    rides its bounds (the fins of an energy-optimal REMUS turn at their 20 deg stop for
    most of it), and a reference at a bound leaves the feedback nothing on that side
    (docs/ocp.md, *A margin for the feedback*).  ``keep_in``: a horizontal keep-in
    region, a convex polygon as half-planes ``(a_north, a_east, b)``, each
    ``a_north * b_x + a_east * b_y <= b`` (m, NED), enforced like the depth band; ``None``
    for none (a survey turn keeps within the area buffered by its run-out)."""

    depth_band_m: tuple[float, float] | None = None
    max_speed_mps: float | None = None
    max_control_rates: tuple[float, ...] | None = None
    control_margin: float = 0.0
    keep_in: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.keep_in is not None:
            rows = np.asarray(self.keep_in, dtype=float)
            if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) == 0:
                raise ProblemError("limits.keep_in", "rows of (a_north, a_east, b)")
            if not np.all(np.isfinite(rows)) or np.any(np.hypot(rows[:, 0], rows[:, 1]) == 0):
                raise ProblemError("limits.keep_in", "finite half-planes with a normal")
        if self.depth_band_m is not None:
            lo, hi = self.depth_band_m
            if np.isnan(lo) or np.isnan(hi) or hi < lo:
                raise ProblemError("limits.depth_band_m", "need z_min <= z_max")
        if self.max_speed_mps is not None and not self.max_speed_mps > 0:
            raise ProblemError("limits.max_speed_mps", "must be > 0")
        if self.max_control_rates is not None:
            rates = np.asarray(self.max_control_rates, dtype=float)
            if rates.ndim != 1 or np.any(np.isnan(rates)) or np.any(rates <= 0):
                raise ProblemError("limits.max_control_rates", "must be positive numbers")
        if not 0.0 <= self.control_margin < 1.0:
            raise ProblemError("limits.control_margin", "must be in [0, 1)")


@dataclass(frozen=True, eq=False)
class RefinementProblem:
    """One refinement request, solver-independent.

    Parameters
    ----------
    plant : Plant
        The vehicle, its actuators (``max_controls`` bound the controls, ``inf``: none),
        the fluid and the constant, uniform current (m/s, NED).  The collocation, the
        open-loop re-simulation, the NLP cache's key and the tracking feedback all use
        ``plant.dynamics``, i.e. ``plant.model_vehicle``: in the ``"ideal"`` fluid the
        vehicle without drag (and lift).  The ideal fluid is accepted rather than
        refused because it is a complete model of its own (the same rigid body, no
        viscous forces), on which a refinement is as well posed as in the viscous
        fluid, and ``POST /v1/refinements`` has always refined the drag-free vehicle for
        ``fluid: "ideal"``.
    start, goal : (13,) arrays
        States ``(b, q, xi)``; build rest states with :func:`models.dynamics.rest_state`.
        The goal attitude is met up to the sign of the quaternion (same rotation).
    horizon : Horizon
    objective : Objective
    limits : PathLimits
    """

    plant: Plant
    start: Array
    goal: Array
    horizon: Horizon
    objective: Objective = field(default_factory=Objective)
    limits: PathLimits = field(default_factory=PathLimits)

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise ProblemError("plant", "must be a models.plant.Plant")
        object.__setattr__(self, "start", _state(self.start, "start"))
        object.__setattr__(self, "goal", _state(self.goal, "goal"))
        rates = self.limits.max_control_rates
        if rates is not None and len(rates) != self.actuators.size:
            raise ProblemError(
                "limits.max_control_rates", f"need one rate per input ({self.actuators.size})"
            )
        if self.objective.kind == "time" and self.horizon.is_fixed:
            raise ProblemError("horizon_s", "a time-optimal problem needs a free horizon")

    @property
    def vehicle(self) -> Vehicle:
        """The vehicle whose dynamics act (``plant.model_vehicle``: no drag in the ideal
        fluid)."""
        return self.plant.model_vehicle

    @property
    def actuators(self) -> ActuatorSet:
        return self.plant.actuators

    @property
    def current_ned(self) -> Array:
        """The constant current (m/s, NED), read-only."""
        return self.plant.current_ned

    @property
    def dynamics(self) -> DynamicsModel:
        """``plant.dynamics``: the one dynamics model of the collocation, the
        re-simulation and the tracking feedback."""
        return self.plant.dynamics

    @property
    def control_scale(self) -> Array:
        """Per-input scale of the energy objective: the bound where finite, else 1."""
        bounds = np.asarray(self.actuators.max_controls, dtype=float)
        return np.where(np.isfinite(bounds), bounds, 1.0)

    @property
    def planning_bounds(self) -> Array:
        """The bounds the refined controls keep to: ``(1 - limits.control_margin)
        max_controls`` (``inf`` where unbounded); the closed loop clips at
        ``max_controls``."""
        bounds = np.asarray(self.actuators.max_controls, dtype=float)
        return (1.0 - self.limits.control_margin) * bounds

    @property
    def control_rates(self) -> tuple[float, ...] | None:
        """Bounds on ``|d sigma_a / dt|`` (units per s): the limits' own, else a physical
        actuator set's rate limits where it has any (``inf`` where none)."""
        if self.limits.max_control_rates is not None:
            return self.limits.max_control_rates
        rates = getattr(self.actuators, "max_rates", None)
        if self.actuators.is_physical and rates is not None and np.any(np.isfinite(rates)):
            return tuple(float(r) for r in rates)
        return None

    @property
    def has_rate_limits(self) -> bool:
        return self.control_rates is not None
