"""Actuator sets: the input vector fields ``Y`` (6 x m) of a vehicle.

An input vector field is a body-velocity 6-vector: the acceleration (m/s^2,
rad/s^2 per unit control) that one unit of its control produces, so the
generalised force of a control ``sigma`` is ``G @ Y @ sigma``.  An actuator
that pushes with the wrench ``w`` (N, N m per unit control, body frame) has
the field ``G^{-1} w``.  The paper's coordinate inputs ``I_i^{-1}`` (Def. 4)
are the columns of ``G^{-1}`` (a unit force along or a unit torque about a body
axis); its torpedo inputs ``T_1..T_5`` (Section 6) are such wrenches too.

A failed actuator is simply removed (:meth:`ActuatorSet.without`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.vehicle import ModelError, Vehicle

Array = NDArray[np.float64]

COORDINATE_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
COORDINATE_UNITS = ("N", "N", "N", "N m", "N m", "N m")


@dataclass(frozen=True, eq=False)
class ActuatorSet:
    """Named input fields with per-input bounds.

    Attributes
    ----------
    fields : (6, m) array
        Input vector fields as columns (body-velocity coordinates, per unit control).
    names : tuple of str
    units : tuple of str
        Unit of each control (``N``, ``N m``, or whatever the wrench is per unit of).
    max_controls : (m,) array
        Bound ``|sigma_a| <= max_controls[a]``; ``inf`` where there is none.
    """

    fields: Array
    names: tuple[str, ...]
    units: tuple[str, ...]
    max_controls: Array

    def __post_init__(self) -> None:
        Y = np.array(self.fields, dtype=float)
        if Y.ndim != 2 or Y.shape[0] != 6:
            raise ModelError("actuators.fields", "each input field must be a 6-vector")
        m = Y.shape[1]
        if m == 0:
            raise ModelError("actuators", "the actuator set is empty (no input fields)")
        if not np.all(np.isfinite(Y)):
            raise ModelError("actuators.fields", "must be finite (no NaN or infinity)")
        scale = np.abs(Y).max()
        for a in range(m):
            if not np.any(Y[:, a] != 0.0):
                raise ModelError(f"actuators.fields[{a}]", "is a field of zeros")
        if m > 6 or np.linalg.matrix_rank(Y, tol=1e-10 * scale) < m:
            raise ModelError(
                "actuators.fields", "input fields must be linearly independent (at most six)"
            )
        if len(self.names) != m or len(set(self.names)) != m:
            raise ModelError("actuators.names", f"need {m} distinct names, got {list(self.names)}")
        if len(self.units) != m:
            raise ModelError("actuators.units", f"need {m} units")
        bounds = np.array(self.max_controls, dtype=float).reshape(-1)
        if bounds.shape != (m,):
            raise ModelError("actuators.max_controls", f"need one bound per input ({m})")
        if np.any(np.isnan(bounds)) or np.any(bounds <= 0):
            raise ModelError("actuators.max_controls", "bounds must be positive")
        Y.setflags(write=False)
        bounds.setflags(write=False)
        object.__setattr__(self, "fields", Y)
        object.__setattr__(self, "max_controls", bounds)
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "units", tuple(self.units))

    @property
    def size(self) -> int:
        """Number of inputs m."""
        return int(self.fields.shape[1])

    @property
    def bounded(self) -> bool:
        return bool(np.all(np.isfinite(self.max_controls)))

    def without(self, *names: str) -> ActuatorSet:
        """The set after the named actuators failed."""
        unknown = set(names) - set(self.names)
        if unknown:
            raise ModelError("actuators", f"unknown actuator(s) {sorted(unknown)}")
        keep = [a for a, n in enumerate(self.names) if n not in names]
        return ActuatorSet(
            fields=self.fields[:, keep],
            names=tuple(self.names[a] for a in keep),
            units=tuple(self.units[a] for a in keep),
            max_controls=self.max_controls[keep],
        )

    def with_bounds(self, max_controls: ArrayLike) -> ActuatorSet:
        return ActuatorSet(self.fields, self.names, self.units, np.asarray(max_controls))

    @property
    def is_physical(self) -> bool:
        """True when the force depends on the state (``models.physical_actuators``)."""
        return False

    def state_wrench(self, xi: Any, sigma: Any) -> Any:
        """The generalised force as a function of the state, or ``None`` for constant
        input fields (the force is then ``G Y sigma``)."""
        return None

    def content_key(self) -> bytes:
        """The numbers the dynamics bake in (a cache key)."""
        return np.asarray(self.fields, dtype=float).tobytes()


def _bounds(max_controls: ArrayLike | None, m: int) -> Array:
    if max_controls is None:
        return np.full(m, np.inf)
    return np.asarray(max_controls, dtype=float)


def from_wrenches(
    vehicle: Vehicle,
    wrenches: ArrayLike,
    names: Sequence[str],
    *,
    units: Sequence[str] | None = None,
    max_controls: ArrayLike | None = None,
) -> ActuatorSet:
    """Actuators given by their generalised force per unit control (6 x m, body frame)."""
    W = np.asarray(wrenches, dtype=float)
    if W.ndim != 2 or W.shape[0] != 6:
        raise ModelError("actuators.wrenches", "each wrench must be a 6-vector")
    m = W.shape[1]
    return ActuatorSet(
        fields=vehicle.metric_inverse @ W,
        names=tuple(names),
        units=tuple(units) if units is not None else ("N",) * m,
        max_controls=_bounds(max_controls, m),
    )


def from_fields(
    fields: ArrayLike,
    names: Sequence[str] | None = None,
    *,
    units: Sequence[str] | None = None,
    max_controls: ArrayLike | None = None,
) -> ActuatorSet:
    """Actuators given directly by their input vector fields (6 x m)."""
    Y = np.asarray(fields, dtype=float)
    if Y.ndim != 2 or Y.shape[0] != 6:
        raise ModelError("actuators.fields", "each input field must be a 6-vector")
    m = Y.shape[1]
    return ActuatorSet(
        fields=Y,
        names=tuple(names) if names is not None else tuple(f"u{a + 1}" for a in range(m)),
        units=tuple(units) if units is not None else ("1",) * m,
        max_controls=_bounds(max_controls, m),
    )


def coordinate_inputs(
    vehicle: Vehicle, indices: Sequence[int], *, max_controls: ArrayLike | None = None
) -> ActuatorSet:
    """The paper's coordinate inputs ``I_i^{-1} = G^{-1} e_i`` for 1-based ``indices``
    (1-3 forces along, 4-6 torques about the body axes)."""
    idx = list(indices)
    if not idx:
        raise ModelError("actuators.coordinates", "the actuator set is empty")
    if any(i not in range(1, 7) for i in idx) or len(set(idx)) != len(idx):
        raise ModelError("actuators.coordinates", "must be distinct integers in 1..6")
    return from_wrenches(
        vehicle,
        np.eye(6)[:, [i - 1 for i in idx]],
        [COORDINATE_NAMES[i - 1] for i in idx],
        units=[COORDINATE_UNITS[i - 1] for i in idx],
        max_controls=max_controls,
    )


def thruster_wrench(position_m: ArrayLike, direction: ArrayLike) -> Array:
    """Wrench ``(n, r x n)`` of a unit force along unit ``direction`` applied at
    ``position_m`` (body frame)."""
    r = np.asarray(position_m, dtype=float)
    n = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm == 0.0:
        raise ModelError("direction", "must be a non-zero finite 3-vector")
    n = n / norm
    return np.concatenate([n, np.cross(r, n)])


@dataclass(frozen=True)
class Thruster:
    """A force actuator: a thruster, or a fin whose lift is the control (N).

    ``position_m`` and ``direction`` are in the body frame; the control is the force
    along ``direction``."""

    name: str
    position_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    max_force_n: float = float("inf")


def from_thrusters(vehicle: Vehicle, thrusters: Sequence[Thruster]) -> ActuatorSet:
    """An actuator set of force actuators placed on the body (paper Remark 3)."""
    wrenches = np.column_stack([thruster_wrench(t.position_m, t.direction) for t in thrusters])
    return from_wrenches(
        vehicle,
        wrenches,
        [t.name for t in thrusters],
        units=["N"] * len(thrusters),
        max_controls=[t.max_force_n for t in thrusters],
    )


# --- the paper's torpedo sets (Section 6) ------------------------------------
#
# The paper writes them as fields: T1 = (1/m1, 0, 0, 0, 0, 0), T2 = (1/m1, 0, 0,
# 0, phi/j2, 0), T3 = (1/m1, 0, 0, 0, 0, psi/j3), T4 = (1/m1, 0, 0, -theta/j1,
# 0, 0), T5 = (cos a/m1, sin a/m2, 0, 0, 0, -d sin a/j3).  Each is G^{-1} times a
# wrench per newton of propeller thrust; for a non-diagonal G the wrench is what
# is kept.  T5 is a force of direction (cos a, sin a, 0) at (-d, 0, 0).

DEFAULT_FIN_GAIN = 0.1  # rad-equivalent gains phi, psi, theta: the paper gives none
DEFAULT_RUDDER_ANGLE_RAD = np.pi / 4  # the paper's V2 = 10 T5 implies none consistently
DEFAULT_RUDDER_ARM_M = 0.7  # paper Section 6


def torpedo_wrenches(
    *,
    pitch_gain: float = DEFAULT_FIN_GAIN,
    yaw_gain: float = DEFAULT_FIN_GAIN,
    roll_gain: float = DEFAULT_FIN_GAIN,
    rudder_angle_rad: float = DEFAULT_RUDDER_ANGLE_RAD,
    rudder_arm_m: float = DEFAULT_RUDDER_ARM_M,
) -> dict[str, Array]:
    """Wrenches of the paper's T1..T5 per newton of thrust."""
    a, d = rudder_angle_rad, rudder_arm_m
    return {
        "T1": np.array([1.0, 0, 0, 0, 0, 0]),
        "T2": np.array([1.0, 0, 0, 0, pitch_gain, 0]),
        "T3": np.array([1.0, 0, 0, 0, 0, yaw_gain]),
        "T4": np.array([1.0, 0, 0, -roll_gain, 0, 0]),
        "T5": thruster_wrench([-d, 0.0, 0.0], [np.cos(a), np.sin(a), 0.0]),
    }


TORPEDO_PRESETS = {
    # preset name -> the paper's inputs it holds
    "torpedo-surge-pitch-yaw": ("T1", "T2", "T3"),  # Section 6, first scenario
    "torpedo-surge-roll-pitch-yaw": ("T1", "T2", "T3", "T4"),  # second scenario
    "torpedo-surge-rudder": ("T1", "T5"),  # the survey mission
}

TORPEDO_PARAMETERS = ("pitch_gain", "yaw_gain", "roll_gain", "rudder_angle_rad", "rudder_arm_m")


def torpedo_inputs(
    vehicle: Vehicle,
    preset: str,
    *,
    max_controls: ArrayLike | None = None,
    **parameters: float,
) -> ActuatorSet:
    """One of :data:`TORPEDO_PRESETS`, with the parameters of :func:`torpedo_wrenches`."""
    if preset not in TORPEDO_PRESETS:
        known = ", ".join(sorted(TORPEDO_PRESETS))
        raise ModelError("actuators.preset", f"unknown preset {preset!r} (known: {known})")
    unknown = set(parameters) - set(TORPEDO_PARAMETERS)
    if unknown:
        raise ModelError("actuators.parameters", f"unknown parameter(s) {sorted(unknown)}")
    for key, value in parameters.items():
        if not np.isfinite(value):
            raise ModelError(f"actuators.parameters.{key}", "must be finite")
    wrenches = torpedo_wrenches(**parameters)
    names = TORPEDO_PRESETS[preset]
    return from_wrenches(
        vehicle,
        np.column_stack([wrenches[n] for n in names]),
        names,
        units=["N"] * len(names),
        max_controls=max_controls,
    )


ACTUATOR_PRESETS = ("coordinates", *TORPEDO_PRESETS)
