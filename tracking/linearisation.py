"""The full forced dynamics linearised in the error state along a reference, and its
exact zero-order-hold discretisation.

Along a reference ``(p_r, R_r, nu_r, Omega_r, u_r)`` the error
``e = [e_p, eta, e_nu, e_Omega]`` of :mod:`tracking.errors` obeys, to first order,

    e_p'     = -[Omega_r]x e_p - [nu_r]x eta + e_nu
    eta'     = -[Omega_r]x eta + e_Omega
    e_xi'    = F_xi e_xi + F_q (dq/deta) eta + F_u (u - u_r)

with ``F = (F_xi, F_q, F_u)`` the Jacobians of the velocity part of the one dynamics
``casadi.Function`` of :mod:`models.dynamics` (drag, restoring forces, actuators; the
current adds only to ``p'`` and cancels in ``e_p'``) and ``dq/deta = 1/2 L(q_r) [0; I]``
for ``q = q_r (x) exp(eta / 2)``.  The first two rows follow from
``d/dt R_r^T (p - p_r) = -[Omega_r] e_p + R_r^T R nu - nu_r`` and
``d/dt (R_r^T R) = (R_r^T R)[Omega] - [Omega_r](R_r^T R)`` with ``R_r^T R = I + [eta]``.
``tests/tracking`` checks them against central differences of the simulator.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.dynamics import CASADI_BUILD_LOCK, STATE_SIZE, DynamicsModel, _content_key
from tracking.errors import ERROR_SIZE

Array = NDArray[np.float64]

_JACOBIANS: OrderedDict[bytes, ca.Function] = OrderedDict()
_CACHED = 32
CHUNK = 256  # design points per mapped call (one map built per model, not per call)


def _jacobian_function(model: DynamicsModel) -> ca.Function:
    """The velocity rows ``[F_q dq/deta, F_xi, F_u]`` (6 x (9 + m)) at ``(x_ref[13],
    u_ref[m])``, mapped over ``CHUNK`` points, cached on the numbers the dynamics bake
    in.  The kinematic rows of ``A`` are assembled in numpy: they are known in closed
    form, and leaving them out more than halves what casadi writes."""
    key = _content_key(model.vehicle, model.actuators)
    with CASADI_BUILD_LOCK:
        mapped = _JACOBIANS.get(key)
        if mapped is None:
            mapped = _build_jacobian_function(model).map(CHUNK)
            _JACOBIANS[key] = mapped
            if len(_JACOBIANS) > _CACHED:
                _JACOBIANS.popitem(last=False)
        else:
            _JACOBIANS.move_to_end(key)
        return mapped


def _build_jacobian_function(model: DynamicsModel) -> ca.Function:
    m = model.actuators.size
    x = ca.SX.sym("x_ref", STATE_SIZE)
    u = ca.SX.sym("u_ref", m)
    xi_dot = model.function(x, u, ca.DM.zeros(3))[7:13]
    q = x[3:7]
    w, qx, qy, qz = q[0], q[1], q[2], q[3]
    # dq/deta = 1/2 L(q) [0; I]: the columns of the left-product matrix of q for x, y, z
    dq_deta = 0.5 * ca.vertcat(
        ca.horzcat(-qx, -qy, -qz),
        ca.horzcat(w, -qz, qy),
        ca.horzcat(qz, w, -qx),
        ca.horzcat(-qy, qx, w),
    )
    F_xi = ca.jacobian(xi_dot, x[7:13])
    F_eta = ca.jacobian(xi_dot, q) @ dq_deta
    F_u = ca.jacobian(xi_dot, u)
    return ca.Function("error_jacobian_rows", [x, u], [ca.densify(ca.horzcat(F_eta, F_xi, F_u))])


def _skew_batch(v: Array) -> Array:
    """``[v]x`` for each row of ``v (N, 3)``: ``(N, 3, 3)``."""
    S = np.zeros((len(v), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return S


def error_jacobians(
    model: DynamicsModel, x_ref: ArrayLike, u_ref: ArrayLike
) -> tuple[Array, Array]:
    """Continuous-time ``A (N, 12, 12)`` and ``B (N, 12, m)`` of the error dynamics at the
    reference states ``x_ref (N, 13)`` and feedforward ``u_ref (N, m)``: the velocity
    rows from mapped calls of the casadi Jacobian, evaluated straight into numpy
    arrays (converting its dense output to numpy cost four times the evaluation), the
    kinematic rows from their closed form."""
    X = np.atleast_2d(np.asarray(x_ref, dtype=float))
    U = np.atleast_2d(np.asarray(u_ref, dtype=float))
    n, m = len(X), model.actuators.size
    width = 9 + m
    mapped = _jacobian_function(model)
    chunks = -(-n // CHUNK)
    # pad to whole chunks with the last point (its rows are dropped again); a C-ordered
    # (CHUNK, 13) block is casadi's column-major (13, CHUNK) input
    Xp = np.ascontiguousarray(np.vstack([X, np.repeat(X[-1:], chunks * CHUNK - n, axis=0)]))
    Up = np.ascontiguousarray(np.vstack([U, np.repeat(U[-1:], chunks * CHUNK - n, axis=0)]))
    # the output, (6, CHUNK (9 + m)) column-major, is (CHUNK, 9 + m, 6) C-ordered
    rows = np.empty((chunks, CHUNK, width, 6))
    buffer, evaluate = mapped.buffer()  # this call's own buffers: thread-safe
    for c in range(chunks):
        block = slice(c * CHUNK, (c + 1) * CHUNK)
        x_c, u_c, out = Xp[block], Up[block], rows[c]
        buffer.set_arg(0, x_c.data)
        buffer.set_arg(1, u_c.data)
        buffer.set_res(0, out.data)
        evaluate()
    J = rows.reshape(chunks * CHUNK, width, 6)[:n].transpose(0, 2, 1)  # (n, 6, 9 + m)
    nu, omega = X[:, 7:10], X[:, 10:13]
    A = np.zeros((n, ERROR_SIZE, ERROR_SIZE))
    A[:, 0:3, 0:3] = A[:, 3:6, 3:6] = -_skew_batch(omega)
    A[:, 0:3, 3:6] = -_skew_batch(nu)
    A[:, 0:3, 6:9] = A[:, 3:6, 9:12] = np.eye(3)
    A[:, 6:12, 3:12] = J[:, :, :9]
    B = np.zeros((n, ERROR_SIZE, m))
    B[:, 6:12, :] = J[:, :, 9:]
    return A, B


def zero_order_hold(A: Array, B: Array, h: ArrayLike) -> tuple[Array, Array]:
    """Exact ZOH discretisation of ``e' = A e + B du`` over steps ``h (N,)`` (s):
    ``[[Phi, Gamma], [0, I]] = exp([[A, B], [0, 0]] h)``: the arithmetic of
    :func:`zero_order_hold_numpy`, step by step in compiled code
    (:mod:`tracking.kernels`; each step its own scaling)."""
    from tracking.kernels import zero_order_hold_compiled

    n = len(B)
    c = np.ascontiguousarray
    Phi, Gamma = zero_order_hold_compiled(
        c(A, dtype=float), c(B, dtype=float), c(np.broadcast_to(h, (n,)), dtype=float)
    )
    return np.asarray(Phi), np.asarray(Gamma)


def zero_order_hold_numpy(A: Array, B: Array, h: ArrayLike) -> tuple[Array, Array]:
    """Exact ZOH discretisation of ``e' = A e + B du`` over steps ``h (N,)`` (s):
    ``[[Phi, Gamma], [0, I]] = exp([[A, B], [0, 0]] h)``, for all steps at once.

    With ``X = A h / 2^s`` and ``Y = B h / 2^s`` (``s`` the fewest halvings that bring
    the block matrix's 1-norm to 1/2), ``Phi = exp(X)`` and ``Gamma = phi_1(X) Y``
    (``phi_1(X) = sum X^k / (k + 1)!``) are degree-12 Taylor polynomials, evaluated by
    Paterson and Stockmeyer's scheme in ``X^4`` (six products of ``n x n`` matrices
    where the plain series of the block matrix took twelve of the larger ones), then
    ``s`` doublings ``Gamma <- (Phi + I) Gamma``, ``Phi <- Phi^2``.  The truncation
    error is below ``(1/2)^13 / 13!`` relative, far under double precision."""
    n, nx, m = B.shape
    steps = np.asarray(h, dtype=float).reshape(n, 1, 1)
    X = A * steps
    Y = B * steps
    norm = (
        float(
            np.maximum(
                np.abs(X).sum(axis=1), np.abs(Y).sum(axis=1).max(axis=1, keepdims=True)
            ).max()
        )
        if n
        else 0.0
    )
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    X /= 2.0**s
    Y /= 2.0**s
    eye = np.eye(nx)
    X2 = X @ X
    X3 = X2 @ X
    X4 = X2 @ X2
    powers = (eye, X, X2, X3)
    c = [1.0 / math.factorial(k) for k in range(14)]

    def group(first: int, coefficients: list[float]) -> Array:
        # sum over i of coefficients[first + i] X^i, i = 0..3 (those that exist)
        out = coefficients[first] * powers[0]
        for i in range(1, 4):
            if first + i < len(coefficients):
                out = out + coefficients[first + i] * powers[i]
        return out

    taylor = c[:13]  # exp: 1 / k!, k = 0..12
    Phi = group(12, taylor) @ X4 + group(8, taylor)
    Phi = Phi @ X4 + group(4, taylor)
    Phi = Phi @ X4 + group(0, taylor)
    # phi_1(X) Y = sum over k of X^k Y / (k + 1)!, k = 0..12, in the same groups
    phi = c[1:14]
    XY = (Y, X @ Y, X2 @ Y, X3 @ Y)

    def group_y(first: int) -> Array:
        out = phi[first] * XY[0]
        for i in range(1, 4):
            if first + i < len(phi):
                out = out + phi[first + i] * XY[i]
        return out

    Gamma = group_y(12)
    for first in (8, 4, 0):
        Gamma = X4 @ Gamma + group_y(first)
    for _ in range(s):
        Gamma = Gamma + Phi @ Gamma
        Phi = Phi @ Phi
    return Phi, Gamma
