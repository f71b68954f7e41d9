"""The Lie group SE(3) in the body-velocity convention of the paper.

A configuration ``g = (R, b)`` is a rotation ``R`` (body to NED spatial frame)
and a position ``b`` (m, NED).  As a homogeneous matrix it is
``[[R, b], [0, 1]]``.  A body velocity (an element of the Lie algebra se(3))
is the 6-vector ``xi = (nu, Omega)``: translational velocity ``nu`` (m/s, body
frame) first, angular velocity ``Omega`` (rad/s, body frame) second, so that
``b' = R nu`` and ``R' = R hat(Omega)`` (paper eqs. 1-2).  Its matrix is
``[[hat(Omega), nu], [0, 0]]``, and the matrix commutator of two of them is
the bracket of paper eq. 31:

    [(nu1, O1), (nu2, O2)] = (O1 x nu2 - O2 x nu1, O1 x O2).

Quaternions are ``(w, x, y, z)`` (scalar first), unit norm, and rotate body
vectors into the spatial frame like ``R``.  Euler angles are ZYX
``(phi, theta, psi)`` = (roll, pitch, yaw) in rad: ``R = Rz(psi) Ry(theta)
Rx(phi)`` (Fossen's convention).

SO(3) exp/log and the quaternion and Euler conversions delegate to
``scipy.spatial.transform.Rotation``, which is robust near angle pi; the
translational part of the SE(3) exponential (the left Jacobian of SO(3)) is
written here with series expansions for small angles.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

Array = NDArray[np.float64]

_SMALL_ANGLE = 1e-4  # below this, use Taylor series: errors are O(theta^4) ~ 1e-16


def hat(omega: ArrayLike) -> Array:
    """Skew-symmetric matrix of a 3-vector (or a stack ``(..., 3)``): ``hat(a) b = a x b``."""
    w = np.asarray(omega, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def vee(matrix: ArrayLike) -> Array:
    """Inverse of :func:`hat`: the 3-vector of a skew-symmetric matrix."""
    m = np.asarray(matrix, dtype=float)
    return np.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]], axis=-1)


def se3_hat(xi: ArrayLike) -> Array:
    """4x4 matrix ``[[hat(Omega), nu], [0, 0]]`` of a body velocity ``xi = (nu, Omega)``."""
    x = np.asarray(xi, dtype=float)
    out = np.zeros(x.shape[:-1] + (4, 4))
    out[..., :3, :3] = hat(x[..., 3:])
    out[..., :3, 3] = x[..., :3]
    return out


def se3_vee(matrix: ArrayLike) -> Array:
    """Inverse of :func:`se3_hat`."""
    m = np.asarray(matrix, dtype=float)
    return np.concatenate([m[..., :3, 3], vee(m[..., :3, :3])], axis=-1)


def lie_bracket(a: ArrayLike, b: ArrayLike) -> Array:
    """Bracket of paper eq. 31: ``[(n1, O1), (n2, O2)] = (O1 x n2 - O2 x n1, O1 x O2)``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n1, o1, n2, o2 = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([np.cross(o1, n2) - np.cross(o2, n1), np.cross(o1, o2)], axis=-1)


def ad_matrix(xi: ArrayLike) -> Array:
    """6x6 matrix of ``ad_xi`` (paper eq. 32): ``[[hat(Omega), hat(nu)], [0, hat(Omega)]]``."""
    x = np.asarray(xi, dtype=float)
    out = np.zeros((6, 6))
    out[:3, :3] = hat(x[3:])
    out[:3, 3:] = hat(x[:3])
    out[3:, 3:] = hat(x[3:])
    return out


# --- SO(3) -------------------------------------------------------------------


def _rodrigues_coefficients(t: Array) -> tuple[Array, Array, Array]:
    """``sin t / t``, ``(1 - cos t) / t^2`` and ``(t - sin t) / t^3`` of angles ``t``
    (rad), with series below ``_SMALL_ANGLE``: the coefficients of exp on SO(3) and of
    its left Jacobian, computed together (one sine and cosine for both)."""
    small = t < _SMALL_ANGLE
    ts = np.where(small, 1.0, t)
    s, t2 = np.sin(ts), t * t
    a = np.where(small, 1.0 - t2 / 6.0, s / ts)
    # 1 - cos t = 2 sin^2(t/2): no cancellation for small t
    b = np.where(small, 0.5 - t2 / 24.0, 2.0 * np.sin(0.5 * ts) ** 2 / (ts * ts))
    c = np.where(small, 1.0 / 6.0 - t2 / 120.0, (ts - s) / ts**3)
    return a, b, c


def _angle(w: Array) -> Array:
    """``|w|`` over the last axis (cheaper than ``np.linalg.norm`` on small stacks)."""
    return np.sqrt(np.einsum("...i,...i->...", w, w))


def _rotation(w: Array, t: Array, a: Array, b: Array) -> Array:
    # R = I + a hat(w) + b hat(w)^2 with hat(w)^2 = w w^T - |w|^2 I: no batched matrix
    # product (slow on stacks of 3x3)
    outer = w[..., :, None] * w[..., None, :]
    diagonal = (1.0 - b * t**2)[..., None, None] * np.eye(3)
    return diagonal + a[..., None, None] * hat(w) + b[..., None, None] * outer


def so3_exp(omega: ArrayLike) -> Array:
    """Rotation matrix ``exp(hat(omega))`` of a rotation vector (rad), or a stack of them
    (Rodrigues' formula, with series below ``1e-4`` rad)."""
    w = np.asarray(omega, dtype=float)
    t = _angle(w)
    a, b, _ = _rodrigues_coefficients(t)
    return _rotation(w, t, a, b)


_NEAR_PI = 0.99  # below cos(theta) = -0.99 the axis comes from the symmetric part


def so3_log(rotation: ArrayLike) -> Array:
    """Rotation vector (rad, norm in [0, pi]) of a rotation matrix, or a stack of them.

    The angle is ``atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2)``; the axis comes from the
    skew part, or near pi (where that part vanishes) from the symmetric part
    ``(R + R^T) / 2 - cos(theta) I = (1 - cos(theta)) u u^T``."""
    R = np.asarray(rotation, dtype=float)
    skew = vee(R - np.swapaxes(R, -1, -2))  # 2 sin(theta) u
    sin_t = 0.5 * np.linalg.norm(skew, axis=-1)
    cos_t = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(sin_t, cos_t)
    small = theta < _SMALL_ANGLE
    near_pi = cos_t < -_NEAR_PI
    # near pi the axis is taken from the symmetric part below; the skew part's factor is
    # not divided there (at pi itself sin(theta) is 0: a division by zero, then replaced)
    safe_sin = np.where(small | near_pi, 1.0, sin_t)
    factor = np.where(small, 0.5 + theta**2 / 12.0, 0.5 * theta / safe_sin)
    out = factor[..., None] * skew
    if np.any(near_pi):
        Rn = R[near_pi] if R.ndim > 2 else R[None]
        cn = np.atleast_1d(cos_t[near_pi] if R.ndim > 2 else cos_t)
        sym = 0.5 * (Rn + np.swapaxes(Rn, -1, -2)) - cn[:, None, None] * np.eye(3)
        k = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        u = sym[np.arange(len(k)), :, k]
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
        sk = skew[near_pi] if R.ndim > 2 else skew[None]
        sign = np.where(np.sum(u * sk, axis=-1) < 0.0, -1.0, 1.0)
        th = np.atleast_1d(theta[near_pi] if R.ndim > 2 else theta)
        axis_vectors = (sign * th)[:, None] * u
        if R.ndim > 2:
            out[near_pi] = axis_vectors
        else:
            out = axis_vectors[0]
    return np.asarray(out)


def so3_left_jacobian(omega: ArrayLike) -> Array:
    """``V(omega) = I + a hat(omega) + b hat(omega)^2``: maps ``nu`` to the translation of exp."""
    w = np.asarray(omega, dtype=float)
    _, a, b = _rodrigues_coefficients(_angle(w))
    W = hat(w)
    eye = np.broadcast_to(np.eye(3), W.shape)
    return eye + a[..., None, None] * W + b[..., None, None] * (W @ W)


def so3_left_jacobian_inverse(omega: ArrayLike) -> Array:
    """Inverse of :func:`so3_left_jacobian`, valid for ``|omega| < 2 pi``."""
    w = np.asarray(omega, dtype=float)
    t = np.linalg.norm(w, axis=-1)
    small = t < _SMALL_ANGLE
    ts = np.where(small, 1.0, t)
    # c = (1 - (t/2) cot(t/2)) / t^2, series 1/12 + t^2/720
    c = np.where(small, 1.0 / 12.0 + t**2 / 720.0, (1.0 - 0.5 * ts / np.tan(0.5 * ts)) / ts**2)
    W = hat(w)
    eye = np.broadcast_to(np.eye(3), W.shape)
    return eye - 0.5 * W + c[..., None, None] * (W @ W)


# --- SE(3) -------------------------------------------------------------------


def se3_from_parts(rotation: ArrayLike, position: ArrayLike) -> Array:
    """Homogeneous 4x4 matrix from ``R`` and ``b``."""
    R = np.asarray(rotation, dtype=float)
    b = np.asarray(position, dtype=float)
    out = np.zeros(R.shape[:-2] + (4, 4))
    out[..., :3, :3] = R
    out[..., :3, 3] = b
    out[..., 3, 3] = 1.0
    return out


def cross(a: Array, b: Array) -> Array:
    """``a x b`` over the last axis (cheaper than ``np.cross`` on small stacks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def se3_exp(xi: ArrayLike) -> Array:
    """Group exponential of ``xi = (nu, Omega)``: the configuration reached from the
    identity after unit time at constant body velocity ``xi``.  Accepts a stack
    ``(..., 6)`` and returns ``(..., 4, 4)``.

    ``R = exp(hat(Omega))`` and ``b = nu + a Omega x nu + c Omega x (Omega x nu)`` with
    ``a = (1 - cos t) / t^2``, ``c = (t - sin t) / t^3`` (the left Jacobian of SO(3))."""
    x = np.asarray(xi, dtype=float)
    nu, om = x[..., :3], x[..., 3:]
    t = _angle(om)
    a, b, c = _rodrigues_coefficients(t)
    w_nu = cross(om, nu)
    out = np.zeros(x.shape[:-1] + (4, 4))
    out[..., :3, :3] = _rotation(om, t, a, b)
    out[..., :3, 3] = nu + b[..., None] * w_nu + c[..., None] * cross(om, w_nu)
    out[..., 3, 3] = 1.0
    return out


def se3_log(g: ArrayLike) -> Array:
    """Inverse of :func:`se3_exp` on rotations of angle below pi (the principal branch)."""
    m = np.asarray(g, dtype=float)
    omega = so3_log(m[..., :3, :3])
    nu = np.einsum("...ij,...j->...i", so3_left_jacobian_inverse(omega), m[..., :3, 3])
    return np.concatenate([nu, omega], axis=-1)


def se3_compose(g1: ArrayLike, g2: ArrayLike) -> Array:
    """Group product ``g1 g2`` (apply ``g2`` in the body frame of ``g1``)."""
    return np.asarray(g1, dtype=float) @ np.asarray(g2, dtype=float)


def se3_inverse(g: ArrayLike) -> Array:
    """Group inverse ``(R^T, -R^T b)``."""
    m = np.asarray(g, dtype=float)
    Rt = np.swapaxes(m[..., :3, :3], -1, -2)
    return se3_from_parts(Rt, -np.einsum("...ij,...j->...i", Rt, m[..., :3, 3]))


def se3_adjoint(g: ArrayLike) -> Array:
    """6x6 matrix of ``Ad_g``: ``Ad_g xi = vee(g hat(xi) g^-1) = (R nu + b x R Omega, R Omega)``."""
    m = np.asarray(g, dtype=float)
    R, b = m[:3, :3], m[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[:3, 3:] = hat(b) @ R
    out[3:, 3:] = R
    return out


def se3_distance(g1: ArrayLike, g2: ArrayLike) -> tuple[float, float]:
    """Position error (m) and attitude error (rad, angle of ``R1^T R2``) between two poses."""
    a = np.asarray(g1, dtype=float)
    b = np.asarray(g2, dtype=float)
    dp = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    da = float(np.linalg.norm(so3_log(a[:3, :3].T @ b[:3, :3])))
    return dp, da


# --- attitude representations ------------------------------------------------


def quaternion_to_rotation(q: ArrayLike) -> Array:
    """Rotation matrix of a quaternion ``(w, x, y, z)``; the quaternion must be unit
    norm to 1e-6 (callers normalise user input first, see :func:`normalize_quaternion`)."""
    qa = np.asarray(q, dtype=float)
    n = np.linalg.norm(qa, axis=-1)
    if np.any(np.abs(n - 1.0) > 1e-6):
        raise ValueError("quaternion must have unit norm")
    return np.asarray(Rotation.from_quat(qa, scalar_first=True).as_matrix())


def rotation_to_quaternion(rotation: ArrayLike) -> Array:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix, with ``w >= 0``."""
    rot = Rotation.from_matrix(np.asarray(rotation, dtype=float))
    q = np.asarray(rot.as_quat(scalar_first=True))
    return np.where(q[..., :1] < 0.0, -q, q)


def normalize_quaternion(q: ArrayLike, tolerance: float = 1e-9) -> Array:
    """Unit quaternion in the direction of ``q``; ``ValueError`` if its norm is below
    ``tolerance`` or not finite (there is no direction to keep)."""
    qa = np.asarray(q, dtype=float)
    n = float(np.linalg.norm(qa))
    if not np.isfinite(n) or n < tolerance:
        raise ValueError("quaternion has zero (or non-finite) norm and cannot be normalised")
    return qa / n


def euler_zyx_to_rotation(phi: float, theta: float, psi: float) -> Array:
    """``R = Rz(psi) Ry(theta) Rx(phi)`` from roll, pitch, yaw (rad)."""
    return np.asarray(Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix())


def rotation_to_euler_zyx(rotation: ArrayLike) -> Array:
    """Roll, pitch, yaw ``(phi, theta, psi)`` in rad of a rotation matrix; at pitch
    +-pi/2 (gimbal lock) roll is set to zero."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock warning: handled as documented
        psi, theta, phi = Rotation.from_matrix(np.asarray(rotation, dtype=float)).as_euler("ZYX")
    return np.array([phi, theta, psi])
