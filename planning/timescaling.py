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


def polynomial_abs_max(p: Polynomial) -> float:
    """``max |p(tau)|`` on ``[0, 1]``, exactly: at the ends or at a real critical point."""
    candidates = [0.0, 1.0]
    if p.degree() >= 2:
        roots = p.deriv().roots()
        real = roots[np.abs(roots.imag) < 1e-9].real
        candidates.extend(float(r) for r in real if 0.0 < r < 1.0)
    return float(np.max(np.abs(p(np.array(candidates)))))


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
    """Least duration (s) of a rest-to-rest segment of displacement ``xi`` under the limits.

    Speed ``|nu| = s' |xi_nu|`` and angular rate ``|Omega| = s' |xi_Omega|`` peak at
    ``peak_rate / T``; each control is ``p_a(tau) / T^2`` (:func:`control_shape`), so the
    duration that brings every control within ``|sigma_a| <= max_controls[a]`` is
    ``sqrt(max |p_a| / max_controls[a])``: the stretch is computed exactly, not searched.

    Returns the duration and the name of the binding limit (``max_speed``,
    ``max_angular_rate`` or ``max_controls[a]``).
    """
    x = np.asarray(xi, dtype=float)
    rate = peak_rate(profile)
    bounds = np.asarray(max_controls, dtype=float)
    options = [
        (rate * float(np.linalg.norm(x[:3])) / max_speed_mps, "max_speed"),
        (rate * float(np.linalg.norm(x[3:])) / max_angular_rate_radps, "max_angular_rate"),
    ]
    for k, p in enumerate(control_shape(profile, alpha, beta)):
        if np.isfinite(bounds[k]):
            duration = float(np.sqrt(polynomial_abs_max(p) / bounds[k]))
            options.append((duration, f"max_controls[{k}]"))
    duration, binding = max(options, key=lambda item: item[0])
    # the bounds hold with equality at the binding limit; keep roundoff on the safe side
    return duration * (1.0 + 1e-12), binding
