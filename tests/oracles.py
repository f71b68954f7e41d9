"""Independent truths for the tests, written from textbook equations, not from models/.

Kirchhoff's equations of a rigid body in a fluid (paper eqs. 3-4 and 18-21),
with momenta ``(P, Pi) = G (nu, Omega)`` in the body frame:

    P'  = P x Omega + f,        Pi' = Pi x Omega + P x nu + tau,

for any symmetric positive-definite G (a full metric couples P and Pi).
"""

from __future__ import annotations

from typing import Any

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


def _cross(a: Array, b: Array) -> Array:
    """``a x b`` of two 3-vectors (``np.cross`` costs ten times as much on one pair)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _hat(w: Array) -> Array:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _quaternion_matrix(q: Array) -> Array:
    """The rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _rotation_log(R: Array) -> Array:
    """``log(R)`` as a rotation vector, angle in ``[0, pi)``: Shepperd's quaternion of
    ``R`` (from its largest diagonal combination), then ``2 atan2(|v|, w) v / |v|``."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    d = (tr, R[0, 0], R[1, 1], R[2, 2])
    i = int(np.argmax(d))
    if i == 0:
        w = 0.5 * np.sqrt(1.0 + tr)
        v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4 * w)
    else:
        a = i - 1
        b, c = (a + 1) % 3, (a + 2) % 3
        va = 0.5 * np.sqrt(1.0 + 2 * R[a, a] - tr)
        v = np.empty(3)
        v[a] = va
        v[b] = (R[b, a] + R[a, b]) / (4 * va)
        v[c] = (R[c, a] + R[a, c]) / (4 * va)
        w = (R[c, b] - R[b, c]) / (4 * va)
    if w < 0:
        w, v = -w, -v
    n = float(np.sqrt(v @ v))
    return v * (2.0 / w if n < 1e-300 else 2.0 * np.arctan2(n, w) / n)


def fly_closed_loop(
    metric: Array,
    drag: Array,
    fields: Array,
    controller: Any,
    start_pose: Array,
    *,
    current_ned: Array | None = None,
    drift_ned: Array | None = None,
    settle_s: float = 2.0,
    rtol: float = 1e-10,
    restoring: tuple[float, float, Array, Array] | None = None,
) -> tuple[Array, Array]:
    """Fly a :class:`tracking.lqr.TrackingController` on Kirchhoff's equations with drag
    (pose as ``(R, b)``, ``R' = R hat(Omega)``, ``b' = R nu + c``), independent of
    ``models.dynamics``, of the casadi closed loop and of ``tracking.errors``: the
    command is the documented law ``clip(u_r - K e)`` written out here (the samples
    interpolated linearly, the quaternion normalised, ``e = [R_r^T (p - p_r),
    log(R_r^T R), xi - xi_r]``), DOP853 restarted at every sample and gain time (the law
    kinks or jumps there).  After the reference's end it is the last pose at rest in the
    water, drifting with ``drift_ned`` (the current the plan was made in; the flight's
    own current is ``current_ned``).  ``restoring = (W, B, r_G, r_B)`` adds gravity and
    buoyancy as Fossen writes them (:func:`fossen_restoring`, in the roll and pitch of
    ``R``).  Returns the final pose (4x4) and body velocity."""
    from scipy.integrate import solve_ivp

    from models.se3 import se3_from_parts

    c = np.zeros(3) if current_ned is None else np.asarray(current_ned, dtype=float)
    drift = np.zeros(3) if drift_ned is None else np.asarray(drift_ned, dtype=float)
    G = np.asarray(metric, dtype=float)
    G_inv = np.linalg.inv(G)
    forcing = G @ np.asarray(fields, dtype=float)  # the body wrench per unit input
    lo, hi = -np.asarray(controller.max_controls), np.asarray(controller.max_controls)

    def rhs(t: float, x: Array, K: Array, k: int) -> Array:
        R = x[3:12].reshape(3, 3)
        xi = x[12:]
        if k < 0:  # after the end: at rest, drifting
            p_r, q_r, xi_r, u_r = rest_p + drift * (t - t_end), rest_q, np.zeros(6), hold
        else:
            a = min(max((t - ts[k]) / (ts[k + 1] - ts[k]), 0.0), 1.0)
            s = (1 - a) * states[k] + a * states[k + 1]
            p_r, q_r, xi_r = s[:3], s[3:7] / np.sqrt(s[3:7] @ s[3:7]), s[7:]
            u_r = (1 - a) * controls[k] + a * controls[k + 1]
        R_r = _quaternion_matrix(q_r)
        e = np.concatenate([R_r.T @ (x[:3] - p_r), _rotation_log(R_r.T @ R), xi - xi_r])
        u = np.minimum(np.maximum(u_r - K @ e, lo), hi)
        nu, om = xi[:3], xi[3:]
        mom = G @ xi
        P, Pi = mom[:3], mom[3:]
        wrench = -drag * xi * np.abs(xi) + forcing @ u
        if restoring is not None:
            roll, pitch = np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
            wrench = wrench + fossen_restoring(*restoring, roll, pitch)
        rate = np.concatenate([_cross(P, om), _cross(Pi, om) + _cross(P, nu)]) + wrench
        return np.concatenate([R @ nu + c, (R @ _hat(om)).ravel(), G_inv @ rate])

    ref = controller.reference
    ts, states, controls = ref.t_s, ref.states, ref.controls
    hold = np.asarray(controller.hold_controls, dtype=float)
    t_end = float(ts[-1])
    rest_p, rest_q = states[-1, :3], states[-1, 3:7] / np.linalg.norm(states[-1, 3:7])
    cuts = np.union1d(np.append(ts, t_end + settle_s), controller.t_s)
    x = np.concatenate([start_pose[:3, 3], start_pose[:3, :3].ravel(), np.zeros(6)])
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        K = controller.gains[int(controller.gain_index(a))]  # the gain that holds on [a, b)
        # the samples the interval lies between (-1 after the end)
        k = -1 if a >= t_end else min(int(np.searchsorted(ts, a, side="right")) - 1, len(ts) - 2)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=rtol, args=(K, k))
        x = sol.y[:, -1]
    return se3_from_parts(x[3:12].reshape(3, 3), x[:3]), x[12:]
