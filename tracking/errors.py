"""The tracking error state and its inverse, in numpy and in casadi.

States are those of :mod:`models.dynamics`: ``x = (p, q, nu, Omega)`` with ``p``
the NED position (m), ``q = (w, x, y, z)`` the attitude quaternion (body to NED),
``nu, Omega`` the body velocity relative to the water (m/s, rad/s).

The error of a state ``x`` against a reference ``x_r`` (12 numbers, in this order,
part of the API):

    e = [R_r^T (p - p_r), log(R_r^T R), nu - nu_r, Omega - Omega_r]

``R_r^T (p - p_r)`` is the position error in the reference's body frame (m);
``log(R_r^T R)`` the rotation vector of the attitude error, also in the reference's
body frame (rad, angle at most pi).  The command is
``u = clip(u_r - K e, -max_controls, +max_controls)``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

Array = NDArray[np.float64]

ERROR_SIZE = 12
ERROR_STATE_TEXT = "e = [R_r^T (p - p_r), log(R_r^T R), nu - nu_r, Omega - Omega_r]"
LAW_TEXT = (
    "u = clip(u_r - K(t) e, -max_controls, +max_controls), K(t) = K_k on [t_k, t_k+1), "
    "u, u_r, K, max_controls in the inputs' units (tracking.units: rpm, deg for physical "
    "actuators); after the last sample the reference is its last pose at rest in the "
    "water, or, when it ends in motion, runs on from it at its last body velocity, in a "
    "straight line over the ground that drifts with tracking.current_ned (the current the "
    "plan was made in: zero for plans in still water), with u_r = hold_controls, and the "
    "last gain holds"
)
ERROR_NAMES = ("x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r")
ERROR_UNITS = ("m",) * 3 + ("rad",) * 3 + ("m/s",) * 3 + ("rad/s",) * 3


def _cross(a: Array, b: Array) -> Array:
    """Row-wise ``a x b`` of (N, 3) arrays (broadcasting); ``np.cross`` costs several
    times as much on arrays this small."""
    return np.stack(
        (
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ),
        axis=1,
    )


def _rotations(q: Array) -> Rotation:
    return Rotation.from_quat(q, scalar_first=True)


def error_state(x: ArrayLike, x_ref: ArrayLike) -> Array:
    """The error ``e`` (``(12,)`` or ``(N, 12)``) of states ``x`` against references
    ``x_ref`` (``(13,)`` or ``(N, 13)``); quaternions need not be normalised.

    Quaternion algebra in plain numpy: the verification evaluates it on every case's
    samples of every plan, where scipy's ``Rotation`` objects took 0.83 ms a call for
    205 samples (about 2.5 ms of a 49 ms plan), this 0.33 ms;
    ``tests/tracking/test_errors.py`` checks it against ``Rotation`` to 1e-12."""
    xs = np.atleast_2d(np.asarray(x, dtype=float))
    rs = np.atleast_2d(np.asarray(x_ref, dtype=float))
    qr = rs[:, 3:7] / np.linalg.norm(rs[:, 3:7], axis=1, keepdims=True)
    qx = xs[:, 3:7] / np.linalg.norm(xs[:, 3:7], axis=1, keepdims=True)
    w1, u1 = qr[:, :1], -qr[:, 1:4]  # the conjugate of q_r: R_r^T
    e = np.empty((max(len(xs), len(rs)), ERROR_SIZE))
    # R_r^T d, by the quaternion sandwich: d + 2 w (u x d) + 2 u x (u x d)
    d = xs[:, 0:3] - rs[:, 0:3]
    t = 2.0 * _cross(u1, d)
    e[:, 0:3] = d + w1 * t + _cross(u1, t)
    # log(R_r^T R): the rotation vector of conj(q_r) q, taken with w >= 0 (angle <= pi)
    w2, u2 = qx[:, :1], qx[:, 1:4]
    w = w1 * w2 - np.sum(u1 * u2, axis=1, keepdims=True)
    v = w1 * u2 + w2 * u1 + _cross(u1, u2)
    flip = np.where(w < 0.0, -1.0, 1.0)
    w, v = w * flip, v * flip
    n = np.linalg.norm(v, axis=1, keepdims=True)
    # angle / |v| = 2 atan2(|v|, w) / |v|, which tends to 2 / w as |v| -> 0
    small = n < 1e-8
    safe_n = np.where(small, 1.0, n)
    scale = np.where(small, 2.0 / np.maximum(w, 1e-300), 2.0 * np.arctan2(n, w) / safe_n)
    e[:, 3:6] = v * scale
    e[:, 6:12] = xs[:, 7:13] - rs[:, 7:13]
    return e[0] if np.ndim(x) == 1 and np.ndim(x_ref) == 1 else e


def state_from_error(x_ref: ArrayLike, e: ArrayLike) -> Array:
    """The state whose error against ``x_ref`` is ``e`` (the inverse of
    :func:`error_state`, for rotation vectors of angle below pi)."""
    r = np.asarray(x_ref, dtype=float)
    err = np.asarray(e, dtype=float)
    R_ref = _rotations(r[3:7])
    x = np.empty(13)
    x[0:3] = r[0:3] + R_ref.apply(err[0:3])
    q = (R_ref * Rotation.from_rotvec(err[3:6])).as_quat(scalar_first=True)
    x[3:7] = q if np.dot(q, r[3:7]) >= 0 else -q  # the reference's hemisphere
    x[7:13] = r[7:13] + err[6:12]
    return x


def quaternion_conjugate_product_casadi(a: ca.SX, b: ca.SX) -> ca.SX:
    """``a^* (x) b`` for quaternions ``(w, x, y, z)``: the rotation ``R_a^T R_b``."""
    aw, av = a[0], -a[1:4]
    bw, bv = b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def rotation_vector_casadi(q: ca.SX) -> ca.SX:
    """Rotation vector of a quaternion (not necessarily unit), angle in ``[0, pi]``.

    ``2 atan2(|v|, w) v / |v|`` with ``w >= 0`` (the shorter way round); the norm is
    evaluated as ``sqrt(|v|^2 + 1e-300)`` so that at ``v = 0`` the ratio is ``1/w``
    (its limit), not ``0/0``."""
    sign = ca.if_else(q[0] < 0, -1.0, 1.0)
    w = sign * q[0]
    v = sign * q[1:4]
    n = ca.sqrt(ca.dot(v, v) + 1e-300)
    return 2.0 * ca.atan2(n, w) / n * v


def error_state_casadi(x: ca.SX, x_ref: ca.SX) -> ca.SX:
    """:func:`error_state` symbolically (the closed-loop simulator's feedback)."""
    from models.dynamics import quaternion_rotation_casadi

    q_ref = x_ref[3:7] / ca.norm_2(x_ref[3:7])
    R_ref = quaternion_rotation_casadi(q_ref)
    e_p = R_ref.T @ (x[0:3] - x_ref[0:3])
    e_r = rotation_vector_casadi(quaternion_conjugate_product_casadi(q_ref, x[3:7]))
    return ca.vertcat(e_p, e_r, x[7:13] - x_ref[7:13])
