"""Open-loop controls along concatenated kinematic motions (Bullo and Lewis, Thm 13.5).

Along a segment ``gamma' = s'(t) xi`` (body velocity, ``xi = L V`` the
decoupling field ``V`` times its extent ``L``) the controls solve

    Y sigma = s'' xi + s'^2 nabla~_xi xi,

``nabla~`` the connection with drag of ``models.connection`` (the viscous
fluid) or the Levi-Civita connection (the ideal fluid).  Because ``s' >= 0``
the drag sign pattern is that of ``xi`` all along.  With ``Y alpha = xi`` and
``Y beta = nabla~_xi xi`` (exact when ``V`` is decoupling) the controls are
polynomials in the local time ``t - t_start`` of each segment:
degree 4 for the cubic profile (as in paper eqs. 43-44), 8 for the quintic.

Coefficients are ascending powers of the local time ``t - t_start_s`` (s); a
control in the actuators' units (N, N m).  They are given per segment rather
than in the absolute time of the paper's eq. 43, whose coefficients (down to
1e-16 t^4 for t near 1e4 s) lose all precision in floating point.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.connection import connection_with_drag
from models.se3 import se3_compose, se3_exp
from models.vehicle import Vehicle
from planning.timescaling import Profile, control_shape_coefficients, scaling

Array = NDArray[np.float64]

# Components of alpha, beta this far below their largest are roundoff of an exact zero
# (a field with no sway has no sway control); zeroing them keeps the simulated state on
# the invariant set the plan lives in (e.g. v = r = 0 on a pure surge, which is
# open-loop unstable in yaw and would amplify a 1e-17 yaw control over hours).
_ROUNDOFF = 1e-12


def segment_control_factors(
    vehicle: Vehicle, fields: ArrayLike, drag: bool, xi: ArrayLike
) -> tuple[Array, Array, float]:
    """``alpha, beta`` with ``Y alpha = xi`` and ``Y beta = nabla~_xi xi``, and the relative
    part of ``nabla~_xi xi`` outside span Y (zero for a decoupling field)."""
    alpha, beta, residual = segment_control_factors_batch(
        vehicle, fields, drag, np.asarray(xi, dtype=float)[None, :]
    )
    return alpha[0], beta[0], float(residual[0])


def segment_control_factors_batch(
    vehicle: Vehicle, fields: ArrayLike, drag: bool, xis: ArrayLike
) -> tuple[Array, Array, Array]:
    """:func:`segment_control_factors` of the rows of ``xis (N, 6)`` at once:
    ``alpha, beta (N, m)`` and the relative residuals ``(N,)``."""
    X = np.asarray(xis, dtype=float)
    Y = np.asarray(fields, dtype=float)
    acceleration = connection_with_drag(vehicle.metric, vehicle.drag if drag else None, X)
    coefficients, *_ = np.linalg.lstsq(Y, np.vstack([X, acceleration]).T, rcond=None)
    alpha, beta = coefficients[:, : len(X)].T, coefficients[:, len(X) :].T
    size = np.linalg.norm(acceleration, axis=1)
    miss = np.linalg.norm(beta @ Y.T - acceleration, axis=1)
    residual = np.where(size > 0, miss / np.where(size > 0, size, 1.0), 0.0)
    scale = np.maximum(np.maximum(np.abs(alpha).max(axis=1), np.abs(beta).max(axis=1)), 1e-300)
    alpha = np.where(np.abs(alpha) < _ROUNDOFF * scale[:, None], 0.0, alpha)
    beta = np.where(np.abs(beta) < _ROUNDOFF * scale[:, None], 0.0, beta)
    return alpha, beta, residual


def segment_control_coefficients(
    profile: Profile, alpha: ArrayLike, beta: ArrayLike, duration_s: float
) -> Array:
    """``(m, n)`` ascending coefficients of the controls in the local time ``t - t_start``.

    ``sigma_a = p_a(t'/T) / T^2`` (:func:`planning.timescaling.control_shape`), so the
    coefficient of ``t'^k`` is that of ``tau^k`` divided by ``T^(k+2)``."""
    T = float(duration_s)
    shapes = control_shape_coefficients(profile, alpha, beta)
    return np.asarray(shapes / T ** (np.arange(shapes.shape[-1]) + 2.0))


@dataclass(frozen=True)
class PiecewisePolynomial:
    """Controls as exact piecewise polynomials: on ``[breakpoints[k], breakpoints[k+1])``
    the control ``a`` is ``sum_j coefficients[k][a, j] (t - breakpoints[k])^j``; zero
    before the first and after the last breakpoint (the vehicle is at rest)."""

    breakpoints: Array
    coefficients: tuple[Array, ...]
    size: int

    def __call__(self, t: ArrayLike) -> Array:
        """Controls at times ``t``: shape ``(m,)`` for a scalar, ``(N, m)`` for an array."""
        ts = np.asarray(t, dtype=float)
        flat = np.atleast_1d(ts)
        out = np.zeros((flat.size, self.size))
        if self.coefficients:
            b = self.breakpoints
            k = np.clip(np.searchsorted(b, flat, side="right") - 1, 0, len(self.coefficients) - 1)
            inside = (flat >= b[0]) & (flat <= b[-1])
            for seg in np.unique(k[inside]):
                mask = inside & (k == seg)
                local = flat[mask] - b[seg]
                c = self.coefficients[seg]
                powers = local[:, None] ** np.arange(c.shape[1])[None, :]
                out[mask] = powers @ c.T
        return out[0] if ts.ndim == 0 else out

    def scalar(self, t: float) -> Array:
        """The controls at one time (the callable the simulator takes, hundreds of calls
        per plan): one power vector and one small matrix product on the segment."""
        b = self.breakpoints
        t = float(t)
        if not self.coefficients or t < b[0] or t > b[-1]:
            return np.zeros(self.size)
        k = min(bisect.bisect_right(b, t) - 1, len(self.coefficients) - 1)
        c = self.coefficients[k]
        return np.asarray(c @ (t - float(b[k])) ** np.arange(c.shape[1]), dtype=float)


@dataclass(frozen=True)
class KinematicSegment:
    """A rest-to-rest kinematic motion ``g(t) = g_begin exp(s(t) xi)`` on
    ``[t_start_s, t_start_s + duration_s]``; ``g_begin`` a 4x4 configuration (NED)."""

    xi: Array
    duration_s: float
    t_start_s: float
    profile: Profile
    g_begin: Array

    def poses(self, t: ArrayLike) -> tuple[Array, Array]:
        """Planned configurations ``(N, 4, 4)`` and body velocities ``(N, 6)`` at ``t``."""
        s, ds, _ = scaling(self.profile, self.duration_s, np.asarray(t, float) - self.t_start_s)
        g = se3_compose(self.g_begin, se3_exp(s[:, None] * self.xi[None, :]))
        return g, ds[:, None] * self.xi[None, :]


def sample_times(total_s: float, dt_s: float, breakpoints: ArrayLike = ()) -> Array:
    """``0, dt, 2 dt, ...`` up to and including ``total_s``, plus the breakpoints."""
    if total_s <= 0:
        return np.zeros(1)
    n = int(np.floor(total_s / dt_s + 1e-9))
    grid = np.arange(n + 1) * dt_s
    extra = [float(b) for b in np.asarray(breakpoints, float).reshape(-1) if 0 <= b <= total_s]
    return np.unique(np.concatenate([grid[grid < total_s], extra, [total_s]]))
