"""Physical actuators: a propeller commanded in rpm, fin pairs commanded in deflection,
thrusters commanded in newtons; their force depends on the state.

Frames and units: body frame (x forward, y starboard, z down).  Inside the model every
command is in SI units: the propeller's shaft speed ``omega`` in rad/s, a fin pair's
deflection ``delta`` in rad, a thruster's force in N.  At the API they are rpm, degrees
and newtons (:meth:`PhysicalActuatorSet.to_api`).

Forces (body frame, at the body velocity ``xi = (u, v, w, p, q, r)`` through the water):

- propeller: thrust ``X = T(n, u)`` along +x and the reaction of its torque,
  ``K = -Q(n, u)`` about x (the torque that turns the propeller rolls the vehicle the
  other way; :class:`Propeller` says where the numbers come from);
- rudder pair: ``Y = -Y_uudr u|u| delta_r``, ``N = -N_uudr u|u| delta_r``;
  stern-plane pair: ``Z = Z_uuds u|u| delta_s``, ``M = M_uuds u|u| delta_s``.  The
  signs are the project's (DESIGN.md): a positive rudder turns the vehicle to starboard,
  a positive stern plane pitches its nose down.  Prestero's published coefficients
  (``N_uudr < 0``, ``M_uuds < 0``) are for his convention, whose positive rudder turns
  to port: his ``delta_r`` is our ``-delta_r``, his ``delta_s`` is ours.  Lift
  grows with the square of the flow speed at the fin and vanishes at rest; ``u|u|``
  (not Prestero's ``u^2``, equal for ``u >= 0``) so that a fin in reversed flow pushes
  the other way, as a flat plate does.  The deflection is bounded by its limit
  (a bound of the command; the data give no stall model and no lag);
- thruster: its force along its direction at its position (:func:`from_thrusters`'s
  wrench).

A fin pair can be jammed at an angle: it is then no command but a constant deflection,
a disturbance that still grows with ``u|u|``.  A removed actuator is simply left out.

The set is an :class:`~models.actuators.ActuatorSet` whose ``fields`` are the
linearisation at the reference straight run (``G^{-1} dF/dsigma`` at the nominal
speed), used where a constant field is needed (the size and independence checks, the
reduced model's analysis); the dynamics use the state-dependent force
(:meth:`PhysicalActuatorSet.wrench`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from models.actuators import ActuatorSet, Thruster, thruster_wrench
from models.vehicle import ModelError, Vehicle

Array = NDArray[np.float64]

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
DEG_PER_RAD = 180.0 / math.pi


@dataclass(frozen=True)
class Propeller:
    """A propeller on the body axis, commanded in rpm.

    Thrust and torque follow the open-water law of a propeller,
    ``T = rho D^4 K_T(J) n|n|`` and ``Q = rho D^5 K_Q(J) n|n|`` with the advance ratio
    ``J = u_a / (n D)`` and ``u_a = (1 - w) u``, ``K_T`` and ``K_Q`` linear in J; for
    ``n < 0`` (reverse) the bollard values ``K_T(0)``, ``K_Q(0)`` act, no J-dependence.
    The magnitude is scaled to the thrust and torque at the nominal operating point
    (``nominal_thrust_n`` and ``nominal_torque_nm`` at ``nominal_rpm`` and
    ``nominal_speed_mps``), so that ``T = nominal_thrust_n (n/n_0)|n/n_0| K_T(J) /
    K_T(J_0)``; ``Q`` likewise.  See :mod:`models.remus100` for the sources.

    Reverse: the published data hold nothing for ``n < 0``; the bollard law is the
    forward one mirrored (an assumption, the REMUS does not reverse in its missions).
    """

    name: str = "propeller"
    nominal_rpm: float = 1500.0
    nominal_thrust_n: float = 3.86
    nominal_torque_nm: float = 0.543
    nominal_speed_mps: float = 1.5
    max_rpm: float = 1500.0
    max_rate_rpm_per_s: float | None = None
    diameter_m: float = 0.14
    wake_fraction: float = 0.056
    kt: tuple[float, float] = (0.4566, -0.4174)  # K_T(J) = kt[0] + kt[1] J
    kq: tuple[float, float] = (0.0700, -0.0585)  # K_Q(J) = kq[0] + kq[1] J

    def __post_init__(self) -> None:
        for name in ("nominal_rpm", "nominal_thrust_n", "max_rpm", "nominal_speed_mps"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ModelError(f"actuators.{self.name}.{name}", "must be a finite number > 0")
        if not (np.isfinite(self.nominal_torque_nm) and self.nominal_torque_nm >= 0):
            raise ModelError(f"actuators.{self.name}.nominal_torque_nm", "must be >= 0")
        if self.max_rate_rpm_per_s is not None and not self.max_rate_rpm_per_s > 0:
            raise ModelError(f"actuators.{self.name}.max_rate_rpm_per_s", "must be > 0")

    @property
    def nominal_rad_s(self) -> float:
        return self.nominal_rpm / RPM_PER_RAD_S

    def _law(self, omega: Any, u: Any, k: tuple[float, float], nominal: float) -> Any:
        """``nominal (n/n_0)|n/n_0| K(J) / K(J_0)``, written without dividing by ``n``:
        ``n^2 K(J) = k0 n|n| + k1 (u_a / D) max(n, 0)``."""
        n = omega / (2 * math.pi)
        n0 = self.nominal_rpm / 60.0
        ua_per_d = (1.0 - self.wake_fraction) / self.diameter_m
        at_nominal = k[0] * n0 * n0 + k[1] * ua_per_d * self.nominal_speed_mps * n0
        shaped = k[0] * n * ca.fabs(n) + k[1] * ua_per_d * u * ca.fmax(n, 0)
        return nominal * shaped / at_nominal

    def thrust(self, omega: Any, u: Any) -> Any:
        """Thrust (N) at shaft speed ``omega`` (rad/s) and surge speed ``u`` (m/s)."""
        return self._law(omega, u, self.kt, self.nominal_thrust_n)

    def torque(self, omega: Any, u: Any) -> Any:
        """Shaft torque (N m); the vehicle feels ``-torque`` about x."""
        return self._law(omega, u, self.kq, self.nominal_torque_nm)

    def shaft_power(self, omega: Any, u: Any) -> Any:
        """``2 pi n Q = omega Q`` (W), what the motor delivers to the shaft."""
        return omega * self.torque(omega, u)


@dataclass(frozen=True)
class FinPair:
    """A pair of fins deflected together: the rudder pair (``plane="rudder"``, force
    along y, moment about z) or the stern planes (``plane="stern"``, z and y).

    ``force_coefficient`` (``Y_uudr`` or ``Z_uuds``, N per (m/s)^2 per rad) and
    ``moment_coefficient`` (``N_uudr`` or ``M_uuds``, N m per (m/s)^2 per rad) are the
    pair's; ``jammed_deg`` makes the pair a fixed deflection instead of a command."""

    name: str
    plane: Literal["rudder", "stern"]
    force_coefficient: float
    moment_coefficient: float
    max_deflection_deg: float = 20.0
    max_rate_deg_s: float | None = None
    jammed_deg: float | None = None

    def __post_init__(self) -> None:
        if self.plane not in ("rudder", "stern"):
            raise ModelError(f"actuators.{self.name}.plane", "must be 'rudder' or 'stern'")
        if not (np.isfinite(self.max_deflection_deg) and 0 < self.max_deflection_deg <= 90):
            raise ModelError(f"actuators.{self.name}.max_deflection_deg", "must be in (0, 90]")
        if self.max_rate_deg_s is not None and not self.max_rate_deg_s > 0:
            raise ModelError(f"actuators.{self.name}.max_rate_deg_s", "must be > 0")
        if self.jammed_deg is not None and not (
            np.isfinite(self.jammed_deg) and abs(self.jammed_deg) <= self.max_deflection_deg
        ):
            raise ModelError(
                f"actuators.{self.name}.jammed_deg",
                f"must be a finite angle within +-{self.max_deflection_deg:g} deg",
            )

    @property
    def is_jammed(self) -> bool:
        return self.jammed_deg is not None

    def wrench(self, u: Any, delta: Any) -> list[Any]:
        """The 6 components of the pair's force at surge speed ``u`` and deflection
        ``delta`` (rad), in the project's sign convention (DESIGN.md): a positive rudder
        turns the vehicle to starboard, a positive stern plane pitches its nose down.

        The coefficients are the published ones, in Prestero's convention.  His stern
        planes agree with ours (``M_uuds < 0``: nose down); his positive rudder turns to
        port (``N_uudr < 0``), so the rudder's force is his at ``-delta``."""
        out: list[Any] = [0.0] * 6
        if self.plane == "rudder":
            lift = -u * ca.fabs(u) * delta  # Prestero's delta_r is -delta
            out[1], out[5] = self.force_coefficient * lift, self.moment_coefficient * lift
        else:
            lift = u * ca.fabs(u) * delta
            out[2], out[4] = self.force_coefficient * lift, self.moment_coefficient * lift
        return out


PhysicalActuator = Propeller | FinPair | Thruster


def _command_kind(actuator: PhysicalActuator) -> tuple[str, str, float]:
    """(internal unit, API unit, API units per internal unit)."""
    if isinstance(actuator, Propeller):
        return "rad/s", "rpm", RPM_PER_RAD_S
    if isinstance(actuator, FinPair):
        return "rad", "deg", DEG_PER_RAD
    return "N", "N", 1.0


@dataclass(frozen=True, eq=False)
class PhysicalActuatorSet(ActuatorSet):
    """Actuators whose force depends on the state (:mod:`models.physical_actuators`).

    ``parts`` lists every actuator, jammed fins included; the commands are those of
    the parts that are not jammed, in order.  ``reference_speed_mps`` is the straight
    run the constant ``fields`` linearise about."""

    parts: tuple[PhysicalActuator, ...] = ()
    reference_speed_mps: float = 1.5
    api_units: tuple[str, ...] = ()
    api_per_internal: Array = field(default_factory=lambda: np.ones(0))
    max_rates: Array = field(default_factory=lambda: np.ones(0))
    vehicle: Vehicle | None = None  # the vehicle the fields were computed for

    @property
    def commanded(self) -> tuple[PhysicalActuator, ...]:
        return tuple(a for a in self.parts if not (isinstance(a, FinPair) and a.is_jammed))

    @property
    def jammed(self) -> tuple[FinPair, ...]:
        return tuple(a for a in self.parts if isinstance(a, FinPair) and a.is_jammed)

    @property
    def propellers(self) -> tuple[Propeller, ...]:
        return tuple(a for a in self.commanded if isinstance(a, Propeller))

    def wrench(self, xi: Any, sigma: Any) -> Any:
        """The generalised force (N, N m; body frame) of commands ``sigma`` (SI) at the
        body velocity ``xi``: a casadi expression (``SX``/``MX``/``DM`` in)."""
        return _total_wrench(self.parts, xi, sigma)

    @property
    def is_physical(self) -> bool:
        return True

    def state_wrench(self, xi: Any, sigma: Any) -> Any:
        return self.wrench(xi, sigma)

    def shaft_power(self, xi: Any, sigma: Any) -> Any:
        """The propellers' shaft power ``sum 2 pi n Q`` (W)."""
        power: Any = 0.0
        for a, actuator in enumerate(self.commanded):
            if isinstance(actuator, Propeller):
                power = power + actuator.shaft_power(sigma[a], xi[0])
        return power

    def to_api(self, sigma: Any) -> Array:
        """Commands in API units (rpm, deg, N); rows are time samples."""
        return np.asarray(sigma, dtype=float) * self.api_per_internal

    def from_api(self, commands: Any) -> Array:
        return np.asarray(commands, dtype=float) / self.api_per_internal

    def content_key(self) -> bytes:
        return super().content_key() + repr((self.parts, self.reference_speed_mps)).encode()

    def without(self, *names: str) -> ActuatorSet:
        unknown = set(names) - {a.name for a in self.parts}
        if unknown:
            raise ModelError("actuators", f"unknown actuator(s) {sorted(unknown)}")
        return self._rebuild([a for a in self.parts if a.name not in names])

    def jam(self, name: str, angle_deg: float) -> PhysicalActuatorSet:
        """The set after the fin pair ``name`` jammed at ``angle_deg``."""
        if not any(isinstance(a, FinPair) and a.name == name for a in self.parts):
            raise ModelError("actuators.jammed", f"no fin pair named {name!r}")
        return self._rebuild(
            [
                FinPair(**{**a.__dict__, "jammed_deg": float(angle_deg)})
                if isinstance(a, FinPair) and a.name == name
                else a
                for a in self.parts
            ]
        )

    def _rebuild(self, parts: Sequence[PhysicalActuator]) -> PhysicalActuatorSet:
        assert self.vehicle is not None
        return physical_actuator_set(
            self.vehicle, parts, reference_speed_mps=self.reference_speed_mps
        )


def _total_wrench(parts: Sequence[PhysicalActuator], xi: Any, sigma: Any) -> Any:
    u = xi[0]
    total: list[Any] = [0.0] * 6
    a = 0
    for actuator in parts:
        if isinstance(actuator, FinPair) and actuator.jammed_deg is not None:
            pieces = actuator.wrench(u, actuator.jammed_deg / DEG_PER_RAD)
        else:
            pieces = _part_wrench(actuator, u, sigma[a])
            a += 1
        total = [t + p for t, p in zip(total, pieces, strict=True)]
    return ca.vertcat(*total)


def _part_wrench(actuator: PhysicalActuator, u: Any, command: Any) -> list[Any]:
    if isinstance(actuator, Propeller):
        out: list[Any] = [0.0] * 6
        out[0] = actuator.thrust(command, u)
        out[3] = -actuator.torque(command, u)
        return out
    if isinstance(actuator, FinPair):
        return actuator.wrench(u, command)
    w = thruster_wrench(actuator.position_m, actuator.direction)
    return [float(w[i]) * command for i in range(6)]


def physical_actuator_set(
    vehicle: Vehicle,
    parts: Sequence[PhysicalActuator],
    *,
    reference_speed_mps: float = 1.5,
) -> PhysicalActuatorSet:
    """A set of physical actuators on ``vehicle``.  Its constant ``fields`` are
    ``G^{-1} dF/dsigma`` on the straight run at ``reference_speed_mps`` with the
    propellers at their nominal speed and the fins at zero."""
    parts = tuple(parts)
    names = [a.name for a in parts]
    if len(set(names)) != len(names):
        raise ModelError("actuators", f"actuator names must be distinct, got {names}")
    commanded = [a for a in parts if not (isinstance(a, FinPair) and a.is_jammed)]
    if not commanded:
        raise ModelError("actuators", "the actuator set is empty (every actuator jammed)")
    m = len(commanded)
    xi = ca.SX.sym("xi", 6)
    sigma = ca.SX.sym("sigma", m)
    jacobian = ca.Function(
        "d_wrench", [xi, sigma], [ca.jacobian(_total_wrench(parts, xi, sigma), sigma)]
    )
    xi0 = np.zeros(6)
    xi0[0] = reference_speed_mps
    sigma0 = np.array(
        [a.nominal_rad_s if isinstance(a, Propeller) else 0.0 for a in commanded], dtype=float
    )
    wrenches = np.asarray(jacobian(xi0, sigma0), dtype=float).reshape(6, m)
    kinds = [_command_kind(a) for a in commanded]
    bounds, rates = [], []
    for a, (_, _, factor) in zip(commanded, kinds, strict=True):
        if isinstance(a, Propeller):
            bounds.append(a.max_rpm / factor)
            rate = a.max_rate_rpm_per_s
        elif isinstance(a, FinPair):
            bounds.append(a.max_deflection_deg / factor)
            rate = a.max_rate_deg_s
        else:
            bounds.append(a.max_force_n)
            rate = None
        rates.append(math.inf if rate is None else rate / factor)
    out = PhysicalActuatorSet(
        fields=vehicle.metric_inverse @ wrenches,
        names=tuple(a.name for a in commanded),
        units=tuple(k[0] for k in kinds),
        max_controls=np.array(bounds, dtype=float),
        parts=parts,
        reference_speed_mps=float(reference_speed_mps),
        api_units=tuple(k[1] for k in kinds),
        api_per_internal=np.array([k[2] for k in kinds], dtype=float),
        max_rates=np.array(rates, dtype=float),
        vehicle=vehicle,
    )
    return out


__all__ = [
    "DEG_PER_RAD",
    "RPM_PER_RAD_S",
    "FinPair",
    "PhysicalActuator",
    "PhysicalActuatorSet",
    "Propeller",
    "physical_actuator_set",
]
