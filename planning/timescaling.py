"""Rest-to-rest time scalings of a kinematic motion.

A segment follows the integral curve of a constant body velocity ``xi`` (a
decoupling field times its extent) from ``s = 0`` to ``s = 1``:
``g(t) = g_0 exp(s(t) xi)``, body velocity ``s'(t) xi``.  The scaling is
``s(t) = f(t / T)`` with a polynomial ``f`` on ``[0, 1]`` that has
``f(0) = 0, f(1) = 1`` and ``f'(0) = f'(1) = 0`` (rest at both ends), and
``f' >= 0`` (the motion never reverses, which keeps the drag sign pattern of
``xi``):

- ``cubic``: ``f = 3 tau^2 - 2 tau^3`` (the paper's Section 6 reparameterisation),
  peak rate ``f' = 3/2`` at ``tau = 1/2``;
- ``quintic``: ``f = 10 tau^3 - 15 tau^4 + 6 tau^5``, which also starts and ends
  with zero acceleration (controls continuous across segments), peak rate
  ``15/8``.

Durations are in s, ``s`` is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Literal

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
Profile = Literal["cubic", "quintic"]
PROFILES: tuple[Profile, ...] = ("cubic", "quintic")

_COEFFICIENTS: dict[str, tuple[float, ...]] = {
    # ascending powers of tau
    "cubic": (0.0, 0.0, 3.0, -2.0),
    "quintic": (0.0, 0.0, 0.0, 10.0, -15.0, 6.0),
}


def profile_polynomial(profile: Profile) -> Polynomial:
    """``f(tau)`` on ``[0, 1]`` as a numpy ``Polynomial`` (ascending coefficients)."""
    try:
        return Polynomial(_COEFFICIENTS[profile])
    except KeyError:
        raise ValueError(f"unknown profile {profile!r} (known: {', '.join(PROFILES)})") from None


def peak_rate(profile: Profile) -> float:
    """``max f'(tau)`` on ``[0, 1]`` (attained at ``tau = 1/2``): 1.5 cubic, 1.875 quintic."""
    return float(profile_polynomial(profile).deriv()(0.5))


def scaling(profile: Profile, duration_s: float, t: ArrayLike) -> tuple[Array, Array, Array]:
    """``s(t), s'(t) (1/s), s''(t) (1/s^2)`` for ``0 <= t <= duration_s`` (clipped outside)."""
    f = profile_polynomial(profile)
    T = float(duration_s)
    tau = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    return f(tau), f.deriv()(tau) / T, f.deriv(2)(tau) / T**2


def control_shape(profile: Profile, alpha: ArrayLike, beta: ArrayLike) -> list[Polynomial]:
    """The controls of a unit-duration segment, one polynomial in ``tau`` per input.

    With ``Y alpha = xi`` and ``Y beta = nabla~_xi xi`` the controls of Bullo and
    Lewis' Thm 13.5, ``sigma = s'' alpha + s'^2 beta``, are ``p_a(t/T) / T^2`` with
    ``p_a = f'' alpha_a + (f')^2 beta_a``: every control scales exactly as ``1/T^2``.
    """
    f = profile_polynomial(profile)
    d1, d2 = f.deriv(), f.deriv(2)
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    return [d2 * float(a[k]) + d1 * d1 * float(b[k]) for k in range(a.size)]


@dataclass(frozen=True)
class _ShapeTerms:
    """``p_a = alpha_a f'' + beta_a f'^2`` and its slope ``alpha_a f''' + beta_a (f'^2)'``
    are linear in four fixed polynomials: their ascending coefficients, padded to one
    length, the degree ``d`` of ``(f'^2)'`` (the slope's degree when ``beta_a != 0``)
    and the roots in ``(0, 1)`` of ``f'''`` (the critical points when ``beta_a = 0``)."""

    f2: Array
    f1_squared: Array
    f3: Array
    f1_squared_slope: Array
    degree: int
    f3_roots: Array


@cache
def _shape_terms(profile: Profile) -> _ShapeTerms:
    f = profile_polynomial(profile)
    d1, d2 = f.deriv(), f.deriv(2)
    terms = [d2, d1 * d1, d2.deriv(), (d1 * d1).deriv()]
    n = max(t.coef.size for t in terms)
    padded = []
    for t in terms:
        c = np.zeros(n)
        c[: t.coef.size] = t.coef
        padded.append(c)
    # roots() is real or complex by the polynomial; one complex array either way, so
    # that the real roots kept are a float array
    roots = np.asarray(d2.deriv().roots() if d2.deriv().degree() >= 1 else [], dtype=complex)
    real: Array = roots[np.abs(roots.imag) < 1e-12].real.astype(np.float64)
    f2, f1_squared, f3, f1_squared_slope = padded
    inside = real[(real > 0.0) & (real < 1.0)]
    return _ShapeTerms(f2, f1_squared, f3, f1_squared_slope, terms[3].degree(), inside)


def control_shape_coefficients(profile: Profile, alpha: ArrayLike, beta: ArrayLike) -> Array:
    """Ascending coefficients in ``tau`` of the shapes of :func:`control_shape`, one row
    per control: ``(..., m, n)`` for ``alpha, beta (..., m)``, as plain arrays."""
    terms = _shape_terms(profile)
    a = np.asarray(alpha, dtype=float)[..., None]
    b = np.asarray(beta, dtype=float)[..., None]
    return np.asarray(a * terms.f2 + b * terms.f1_squared)


def control_shape_abs_max(profile: Profile, alpha: ArrayLike, beta: ArrayLike) -> Array:
    """``max |p_a(tau)|`` on ``[0, 1]`` of the control shapes of :func:`control_shape`,
    for ``alpha, beta`` of shape ``(..., m)`` at once.

    Exact: the maximum is at an end or at a real critical point, a root of the slope,
    found as an eigenvalue of its companion matrix (what ``np.roots`` does, here
    batched over every control of every segment: the planner calls this for each
    candidate plan)."""
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    terms = _shape_terms(profile)
    flat_a, flat_b = a.reshape(-1), b.reshape(-1)
    shapes = control_shape_coefficients(profile, flat_a, flat_b)  # (K, n)
    d = terms.degree
    taus = np.full((flat_a.size, d + 2), np.nan)
    taus[:, 0], taus[:, 1] = 0.0, 1.0
    general = flat_b != 0.0
    if np.any(general):
        ga, gb = flat_a[general, None], flat_b[general, None]
        slope = ga * terms.f3[:d] + gb * terms.f1_squared_slope[:d]
        monic = slope / (gb * terms.f1_squared_slope[d])  # ascending c_0 .. c_{d-1}
        companion = np.zeros((monic.shape[0], d, d))
        companion[:, np.arange(1, d), np.arange(d - 1)] = 1.0
        companion[:, :, -1] = -monic
        roots = np.linalg.eigvals(companion)
        real = np.where(np.abs(roots.imag) < 1e-9, roots.real, np.nan)
        taus[general, 2:] = np.where((real > 0.0) & (real < 1.0), real, np.nan)
    fixed = terms.f3_roots
    if fixed.size and not np.all(general):
        taus[~general, 2 : 2 + fixed.size] = fixed
    powers = np.nan_to_num(taus)[:, :, None] ** np.arange(shapes.shape[1])
    values = np.abs(np.einsum("kjn,kn->kj", powers, shapes))
    values[np.isnan(taus)] = 0.0
    return values.max(axis=1).reshape(a.shape)


def minimum_durations(
    profile: Profile,
    xis: ArrayLike,
    alpha: ArrayLike,
    beta: ArrayLike,
    *,
    max_speed_mps: float,
    max_angular_rate_radps: float,
    max_controls: ArrayLike,
) -> tuple[Array, list[str]]:
    """Least durations (s) of rest-to-rest segments of displacements ``xis (N, 6)``
    under the limits, with ``alpha, beta (N, m)`` their control factors.

    Speed ``|nu| = s' |xi_nu|`` and angular rate ``|Omega| = s' |xi_Omega|`` peak at
    ``peak_rate / T``; each control is ``p_a(tau) / T^2`` (:func:`control_shape`), so the
    duration that brings every control within ``|sigma_a| <= max_controls[a]`` is
    ``sqrt(max |p_a| / max_controls[a])``: the stretch is computed exactly, not searched.

    Returns the durations and the names of the binding limits (``max_speed``,
    ``max_angular_rate`` or ``max_controls[a]``).
    """
    x = np.atleast_2d(np.asarray(xis, dtype=float))
    rate = peak_rate(profile)
    bounds = np.asarray(max_controls, dtype=float)
    finite = np.flatnonzero(np.isfinite(bounds))
    peaks = control_shape_abs_max(profile, np.atleast_2d(alpha), np.atleast_2d(beta))
    options = np.column_stack(
        [
            rate * np.linalg.norm(x[:, :3], axis=1) / max_speed_mps,
            rate * np.linalg.norm(x[:, 3:], axis=1) / max_angular_rate_radps,
            np.sqrt(peaks[:, finite] / bounds[finite]),
        ]
    )
    names = ["max_speed", "max_angular_rate"] + [f"max_controls[{k}]" for k in finite]
    binding = np.argmax(options, axis=1)  # the first of the largest, as max() picks
    # the bounds hold with equality at the binding limit; keep roundoff on the safe side
    durations = options[np.arange(x.shape[0]), binding] * (1.0 + 1e-12)
    return durations, [names[k] for k in binding]


def minimum_duration(
    profile: Profile,
    xi: ArrayLike,
    alpha: ArrayLike,
    beta: ArrayLike,
    *,
    max_speed_mps: float,
    max_angular_rate_radps: float,
    max_controls: ArrayLike,
) -> tuple[float, str]:
    """:func:`minimum_durations` of one segment: its least duration (s) and binding limit."""
    durations, binding = minimum_durations(
        profile,
        np.asarray(xi, dtype=float)[None, :],
        np.asarray(alpha, dtype=float)[None, :],
        np.asarray(beta, dtype=float)[None, :],
        max_speed_mps=max_speed_mps,
        max_angular_rate_radps=max_angular_rate_radps,
        max_controls=max_controls,
    )
    return float(durations[0]), binding[0]
