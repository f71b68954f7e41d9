"""Trim: the steady straight run of a vehicle at a fixed propeller speed.

A straight run holds ``xi' = 0`` with no rotation (``p = q = r = 0``).  For a physical
vehicle it is not level: the propeller's torque rolls it until ``z_g W`` balances the
torque, and positive buoyancy needs a pitch and a stern-plane angle.  The unknowns are the
surge, sway and heave speeds, the roll and pitch angles and the commands other than the
propeller's; the equations the six velocity rates.  More unknowns than equations (a
rudder and a sideslip both balance the sway force) are resolved by least squares from
the level run, which picks the nearest solution.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from models.dynamics import STATE_SIZE, DynamicsModel
from models.se3 import euler_zyx_to_rotation, quaternion_to_rotation, rotation_to_quaternion

Array = NDArray[np.float64]


# the equations of a trim, in the order of its residuals: the body-velocity rates
# (surge, sway, heave in m/s^2; roll, pitch, yaw in rad/s^2) and, for a level run, the
# climb rate (m/s)
TRIM_EQUATIONS = ("surge", "sway", "heave", "roll", "pitch", "yaw", "climb")
TRIM_UNITS = ("m/s^2", "m/s^2", "m/s^2", "rad/s^2", "rad/s^2", "rad/s^2", "m/s")


@dataclass(frozen=True)
class Trim:
    """A straight-run trim: ``state`` (13, heading north at the origin), ``controls``
    (SI), ``residual`` (the largest velocity rate left, m/s^2 or rad/s^2) and
    ``residuals`` (each equation's, in the order of :data:`TRIM_EQUATIONS`)."""

    state: Array
    controls: Array
    residual: float
    residuals: Array = field(default_factory=lambda: np.zeros(0))

    def unbalanced(self, tolerance: float = 1e-8) -> list[str]:
        """The equations left above ``tolerance``, largest first (``"sway"``); one that
        did not evaluate to a finite number counts as the largest (NaN compares false,
        so it would otherwise look balanced)."""
        left = np.abs(self.residuals)
        left = np.where(np.isfinite(left), left, np.inf)
        order = np.argsort(-left, kind="stable")
        return [TRIM_EQUATIONS[i] for i in order if left[i] > tolerance]


def straight_run_trim(model: DynamicsModel, propeller_rad_s: float, *, level: bool = True) -> Trim:
    """The trim of ``model`` (physical actuators, the propeller first) at
    ``propeller_rad_s``, heading north, at the origin; ``level``: at constant depth (a
    positively buoyant vehicle also trims climbing, nose up, its buoyancy pushing it)."""
    f = model.evaluator()
    m = model.actuators.size
    speed = float(getattr(model.actuators, "reference_speed_mps", 1.0))

    def unpack(z: Array) -> tuple[Array, Array]:
        u, v, w, roll, pitch = z[:5]
        x = np.zeros(STATE_SIZE)
        x[3:7] = rotation_to_quaternion(euler_zyx_to_rotation(roll, pitch, 0.0))
        x[7:10] = (u, v, w)
        sigma = np.concatenate([[propeller_rad_s], z[5:]])
        return x, sigma

    def residual(z: Array) -> Array:
        x, sigma = unpack(z)
        rates = np.asarray(f(x, sigma, np.zeros(3))[7:13])
        if not level:
            return rates
        climb = (quaternion_to_rotation(x[3:7]) @ x[7:10])[2]
        return np.concatenate([rates, [climb]])

    start = np.zeros(5 + m - 1)
    start[0] = speed
    sol = least_squares(residual, start, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x, sigma = unpack(sol.x)
    left = np.asarray(residual(sol.x), dtype=float)
    return Trim(x, sigma, float(np.max(np.abs(left))), left)


def steady_turn(
    model: DynamicsModel, propeller_rad_s: float, rudder_rad: float, start: Trim | None = None
) -> tuple[Trim, float]:
    """The steady level turn of ``model`` (``remus100-fins``: propeller, rudder, stern
    planes) at a rudder angle: unknowns surge, sway and heave speed, roll, pitch, turn
    rate and stern planes; equations the six velocity rates and a level flight path.
    Returns the trim (its state heading north) and the turn rate (rad/s, about down).
    ``start``: a nearby solution to continue from (the straight run by default)."""
    f = model.evaluator()
    base = start if start is not None else straight_run_trim(model, propeller_rad_s)

    def unpack(z: Array) -> tuple[Array, Array]:
        u, v, w, roll, pitch, rate, stern = z
        R = euler_zyx_to_rotation(roll, pitch, 0.0)
        x = np.zeros(STATE_SIZE)
        x[3:7] = rotation_to_quaternion(R)
        x[7:10] = (u, v, w)
        x[10:13] = R.T @ np.array([0.0, 0.0, rate])  # a turn about the vertical
        return x, np.array([propeller_rad_s, rudder_rad, stern])

    def residual(z: Array) -> Array:
        x, sigma = unpack(z)
        climb = (quaternion_to_rotation(x[3:7]) @ x[7:10])[2]
        return np.concatenate([np.asarray(f(x, sigma, np.zeros(3))[7:13]), [climb]])

    R0 = quaternion_to_rotation(base.state[3:7])
    roll0 = float(np.arctan2(R0[2, 1], R0[2, 2]))
    pitch0 = float(-np.arcsin(R0[2, 0]))
    rate0 = float((R0 @ base.state[10:13])[2])
    z0 = np.r_[base.state[7:10], roll0, pitch0, rate0, base.controls[-1]]
    sol = least_squares(residual, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    x, sigma = unpack(sol.x)
    left = np.asarray(residual(sol.x), dtype=float)
    return Trim(x, sigma, float(np.max(np.abs(left))), left), float(sol.x[5])


def turned(trim: Trim, position_m: Array, heading_rad: float) -> Array:
    """The trim state moved to ``position_m`` and turned to ``heading_rad`` (a yaw is a
    symmetry of the dynamics without current, so it is a trim too)."""
    x = trim.state.copy()
    R = euler_zyx_to_rotation(0.0, 0.0, heading_rad) @ quaternion_to_rotation(x[3:7])
    x[0:3] = position_m
    x[3:7] = rotation_to_quaternion(R)
    return x


__all__ = ["Trim", "straight_run_trim", "turned"]
