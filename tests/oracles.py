"""Independent truths for the tests, written from textbook equations, not from models/.

Kirchhoff's equations of a rigid body in a fluid (paper eqs. 3-4 and 18-21),
with momenta ``(P, Pi) = G (nu, Omega)`` in the body frame:

    P'  = P x Omega + f,        Pi' = Pi x Omega + P x nu + tau,

for any symmetric positive-definite G (a full metric couples P and Pi).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def kirchhoff_momentum_rate(metric: Array, xi: Array, wrench: Array | None = None) -> Array:
    """``d/dt (P, Pi)`` of Kirchhoff's equations under an external body wrench."""
    mom = metric @ xi
    P, Pi = mom[:3], mom[3:]
    nu, om = xi[:3], xi[3:]
    rate = np.concatenate([np.cross(P, om), np.cross(Pi, om) + np.cross(P, nu)])
    return rate if wrench is None else rate + wrench


def kirchhoff_velocity_rate(metric: Array, xi: Array, wrench: Array | None = None) -> Array:
    """``xi'`` from Kirchhoff: ``G^{-1} d/dt (P, Pi)``."""
    return np.linalg.solve(metric, kirchhoff_momentum_rate(metric, xi, wrench))


def paper_eq9_acceleration(diagonal: Array, xi: Array, xi_dot: Array) -> Array:
    """Paper eq. 9 for ``G = diag(m1, m2, m3, j1, j2, j3)``:
    ``(nu' + M^-1 (Omega x M nu), Omega' + J^-1 (Omega x J Omega + nu x M nu))``."""
    M, J = diagonal[:3], diagonal[3:]
    nu, om = xi[:3], xi[3:]
    return np.concatenate(
        [
            xi_dot[:3] + np.cross(om, M * nu) / M,
            xi_dot[3:] + (np.cross(om, J * om) + np.cross(nu, M * nu)) / J,
        ]
    )


def fossen_restoring(
    weight: float, buoyancy: float, r_g: Array, r_b: Array, phi: float, theta: float
) -> Array:
    """The restoring wrench ``-g(eta)`` of Fossen (Handbook of Marine Craft Hydrodynamics,
    2011, eq. 4.6) at roll ``phi`` and pitch ``theta``.  Paper eq. 13 (times G) is the
    same except for the sign of the ``x_G W - x_B B`` term of the pitch moment."""
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    xg, yg, zg = r_g
    xb, yb, zb = r_b
    W, B = weight, buoyancy
    return np.array(
        [
            -(W - B) * st,
            (W - B) * ct * sf,
            (W - B) * ct * cf,
            (yg * W - yb * B) * ct * cf - (zg * W - zb * B) * ct * sf,
            -((zg * W - zb * B) * st + (xg * W - xb * B) * ct * cf),
            (xg * W - xb * B) * ct * sf + (yg * W - yb * B) * st,
        ]
    )


def random_spd(rng: np.random.Generator, size: int = 6, condition: float = 50.0) -> Array:
    """A random symmetric positive-definite matrix with eigenvalues in [1, condition]."""
    q, _ = np.linalg.qr(rng.standard_normal((size, size)))
    return (q * rng.uniform(1.0, condition, size)) @ q.T
