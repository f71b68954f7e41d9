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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from models.dynamics import STATE_SIZE, DynamicsModel
from models.se3 import euler_zyx_to_rotation, quaternion_to_rotation, rotation_to_quaternion

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Trim:
    """A straight-run trim: ``state`` (13, heading north at the origin), ``controls``
    (SI), and ``residual`` (the largest velocity rate left, m/s^2 or rad/s^2)."""

    state: Array
    controls: Array
    residual: float


def straight_run_trim(model: DynamicsModel, propeller_rad_s: float) -> Trim:
    """The trim of ``model`` (physical actuators, the propeller first) at
    ``propeller_rad_s``, heading north, at the origin."""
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
        return np.asarray(f(x, sigma, np.zeros(3))[7:13])

    start = np.zeros(5 + m - 1)
    start[0] = speed
    sol = least_squares(residual, start, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x, sigma = unpack(sol.x)
    return Trim(x, sigma, float(np.max(np.abs(residual(sol.x)))))


def turned(trim: Trim, position_m: Array, heading_rad: float) -> Array:
    """The trim state moved to ``position_m`` and turned to ``heading_rad`` (a yaw is a
    symmetry of the dynamics without current, so it is a trim too)."""
    x = trim.state.copy()
    R = euler_zyx_to_rotation(0.0, 0.0, heading_rad) @ quaternion_to_rotation(x[3:7])
    x[0:3] = position_m
    x[3:7] = rotation_to_quaternion(R)
    return x


__all__ = ["Trim", "straight_run_trim", "turned"]
