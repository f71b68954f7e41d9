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

from collections import OrderedDict

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.dynamics import CASADI_BUILD_LOCK, STATE_SIZE, DynamicsModel, _content_key
from tracking.errors import ERROR_SIZE

Array = NDArray[np.float64]

_JACOBIANS: OrderedDict[bytes, tuple[ca.Function, ca.Function]] = OrderedDict()
_CACHED = 32
CHUNK = 256  # design points per mapped call (one map built per model, not per call)


def _skew(v: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0)
    )


def _jacobian_function(model: DynamicsModel) -> tuple[ca.Function, ca.Function]:
    """``error_jacobians(x_ref[13], u_ref[m]) -> (A[12x12], B[12xm])`` and its map over
    ``CHUNK`` points, cached on the numbers the dynamics bake in."""
    key = _content_key(model.vehicle, model.actuators)
    with CASADI_BUILD_LOCK:
        functions = _JACOBIANS.get(key)
        if functions is None:
            function = _build_jacobian_function(model)
            functions = (function, function.map(CHUNK))
            _JACOBIANS[key] = functions
            if len(_JACOBIANS) > _CACHED:
                _JACOBIANS.popitem(last=False)
        else:
            _JACOBIANS.move_to_end(key)
        return functions


def _build_jacobian_function(model: DynamicsModel) -> ca.Function:
    m = model.actuators.size
    x = ca.SX.sym("x_ref", STATE_SIZE)
    u = ca.SX.sym("u_ref", m)
    xi_dot = model.function(x, u, ca.DM.zeros(3))[7:13]
    q = x[3:7]
    nu, omega = x[7:10], x[10:13]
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
    zero3 = ca.SX.zeros(3, 3)
    eye3 = ca.SX.eye(3)
    A = ca.vertcat(
        ca.horzcat(-_skew(omega), -_skew(nu), eye3, zero3),
        ca.horzcat(zero3, -_skew(omega), zero3, eye3),
        ca.horzcat(ca.SX.zeros(6, 3), F_eta, F_xi),
    )
    B = ca.vertcat(ca.SX.zeros(6, m), F_u)
    return ca.Function("error_jacobians", [x, u], [ca.densify(A), ca.densify(B)])


def error_jacobians(
    model: DynamicsModel, x_ref: ArrayLike, u_ref: ArrayLike
) -> tuple[Array, Array]:
    """Continuous-time ``A (N, 12, 12)`` and ``B (N, 12, m)`` of the error dynamics at the
    reference states ``x_ref (N, 13)`` and feedforward ``u_ref (N, m)``, all samples in
    one mapped call of the casadi Jacobian."""
    X = np.atleast_2d(np.asarray(x_ref, dtype=float))
    U = np.atleast_2d(np.asarray(u_ref, dtype=float))
    n, m = len(X), model.actuators.size
    _, mapped = _jacobian_function(model)
    chunks = -(-n // CHUNK)
    # pad to whole chunks with the last point (its Jacobians are dropped again)
    Xp = np.vstack([X, np.repeat(X[-1:], chunks * CHUNK - n, axis=0)])
    Up = np.vstack([U, np.repeat(U[-1:], chunks * CHUNK - n, axis=0)])
    A = np.empty((chunks * CHUNK, ERROR_SIZE, ERROR_SIZE))
    B = np.empty((chunks * CHUNK, ERROR_SIZE, m))
    for c in range(chunks):
        rows = slice(c * CHUNK, (c + 1) * CHUNK)
        A_flat, B_flat = mapped(Xp[rows].T, Up[rows].T)
        # casadi stacks the results side by side, each column-major
        A[rows] = np.asarray(A_flat).reshape(ERROR_SIZE, CHUNK, ERROR_SIZE).transpose(1, 0, 2)
        B[rows] = np.asarray(B_flat).reshape(ERROR_SIZE, CHUNK, m).transpose(1, 0, 2)
    return A[:n], B[:n]


def zero_order_hold(A: Array, B: Array, h: ArrayLike) -> tuple[Array, Array]:
    """Exact ZOH discretisation of ``e' = A e + B du`` over steps ``h (N,)`` (s):
    ``[[Phi, Gamma], [0, I]] = exp([[A, B], [0, 0]] h)``, for all steps at once.

    The matrix exponential is a degree-12 Taylor polynomial of the matrix scaled by
    ``2^-s`` (so that its 1-norm is at most 1/2), then squared ``s`` times: its error
    is below ``(1/2)^13 / 13!`` relative, far under double precision."""
    n, nx, m = B.shape
    steps = np.asarray(h, dtype=float).reshape(n, 1, 1)
    M = np.zeros((n, nx + m, nx + m))
    M[:, :nx, :nx] = A * steps
    M[:, :nx, nx:] = B * steps
    norm = float(np.abs(M).sum(axis=1).max()) if n else 0.0
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    M /= 2.0**s
    E = np.broadcast_to(np.eye(nx + m), M.shape).copy()
    term = E.copy()
    for k in range(1, 13):
        term = term @ M / k
        E += term
    for _ in range(s):
        E = E @ E
    return E[:, :nx, :nx], E[:, :nx, nx:]
