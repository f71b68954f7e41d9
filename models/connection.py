"""The Levi-Civita connection of a left-invariant metric on SE(3), and drag.

All vectors are body velocities ``(nu, Omega)`` and all fields are
left-invariant, so a connection is a bilinear map on R^6 (paper eqs. 28-33):

    nabla_a b = 1/2 [a, b] + 1/2 <a : b>,
    <a : b>   = -G^{-1} (ad_a^T G b + ad_b^T G a),

with the bracket of paper eq. 31.  Along a curve with body velocity ``xi`` the
acceleration is ``xi' + G^{-1}(-ad_xi^T G xi)`` = ``xi' + nabla_xi xi``
(Kirchhoff, paper eq. 9).

Drag.  The drag force ``-D xi|xi|`` moves to the left of Newton's law
``G (nabla_xi xi) = -D xi|xi| + G Y sigma``, so the connection with drag is

    nabla~_V V = nabla_V V + G^{-1} D (V * |V|).

On each orthant of velocities (sign pattern ``s``) the drag part is the
symmetric (1,2)-tensor ``Delta_s(a, b) = G^{-1} D diag(s) (a * b)``; for
``s = +1`` in the standard basis ``Delta(X_i, X_i) = +D_i/G_ii X_i``.  The
paper's Table 2 and eq. 38 print ``-D_i/G_ii X_i``: that sign is the force,
not what the controls must supply (see ``docs/paper-notes.md``).  Because the
drag is odd in ``V`` while ``nabla_V V`` is even, ``V`` decoupling does not
make ``-V`` decoupling.
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from models.se3 import ad_matrix, cross, lie_bracket

Array = NDArray[np.float64]


def ad_transpose(xi: ArrayLike, mu: ArrayLike) -> Array:
    """``ad_xi^T mu = (-Omega x mu_n, -nu x mu_n - Omega x mu_O)`` for a covector ``mu``."""
    x = np.asarray(xi, dtype=float)
    m = np.asarray(mu, dtype=float)
    nu, om = x[..., :3], x[..., 3:]
    mn, mo = m[..., :3], m[..., 3:]
    return np.concatenate([-cross(om, mn), -cross(nu, mn) - cross(om, mo)], axis=-1)


def _solve_rows(G: Array, v: Array) -> Array:
    """``G^{-1} v`` for a vector or for each row of a stack ``(N, 6)``."""
    out = np.linalg.solve(G, v.T).T if v.ndim > 1 else np.linalg.solve(G, v)
    return np.asarray(out, dtype=float)


def symmetric_product(metric: ArrayLike, a: ArrayLike, b: ArrayLike) -> Array:
    """``<a : b> = -G^{-1}(ad_a^T G b + ad_b^T G a)``."""
    G = np.asarray(metric, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    rhs = ad_transpose(a, b @ G.T) + ad_transpose(b, a @ G.T)
    return -_solve_rows(G, rhs)


def levi_civita(metric: ArrayLike, a: ArrayLike, b: ArrayLike) -> Array:
    """``nabla_a b`` for left-invariant fields ``a``, ``b`` (body-velocity 6-vectors)."""
    return 0.5 * lie_bracket(a, b) + 0.5 * symmetric_product(metric, a, b)


def geodesic_acceleration(metric: ArrayLike, xi: ArrayLike) -> Array:
    """``nabla_xi xi = -G^{-1} ad_xi^T G xi``; for a diagonal metric this is
    ``(M^{-1}(Omega x M nu), J^{-1}(Omega x J Omega + nu x M nu))`` (paper eq. 9).
    ``xi`` is a 6-vector or a stack ``(N, 6)`` (one acceleration per row)."""
    G = np.asarray(metric, dtype=float)
    x = np.asarray(xi, dtype=float)
    return -_solve_rows(G, ad_transpose(x, x @ G.T))


def drag_acceleration(metric: ArrayLike, drag: ArrayLike, xi: ArrayLike) -> Array:
    """``G^{-1} D (xi * |xi|)``: the acceleration the controls supply against drag
    (a 6-vector or a stack ``(N, 6)``)."""
    x = np.asarray(xi, dtype=float)
    return _solve_rows(np.asarray(metric, dtype=float), np.asarray(drag) * x * np.abs(x))


def connection_with_drag(metric: ArrayLike, drag: ArrayLike | None, v: ArrayLike) -> Array:
    """``nabla~_V V = nabla_V V + G^{-1} D V|V|`` (``drag=None``: ideal fluid), of a
    6-vector or of each row of a stack ``(N, 6)``."""
    out = geodesic_acceleration(metric, v)
    if drag is not None:
        out = out + drag_acceleration(metric, drag, v)
    return out


def drag_tensor(metric: ArrayLike, drag: ArrayLike, signs: ArrayLike) -> Array:
    """``Delta_s[i, j, k]``: component ``i`` of ``Delta_s(X_j, X_k)`` for sign pattern ``s``.

    ``Delta_s(a, b) = G^{-1} D diag(s) (a * b)``, so that on the orthant of ``s``,
    ``Delta_s(V, V) = G^{-1} D V|V|``."""
    G = np.asarray(metric, dtype=float)
    ds = np.asarray(drag, dtype=float) * np.asarray(signs, dtype=float)
    out = np.zeros((6, 6, 6))
    Ginv = np.linalg.inv(G)
    for j in range(6):
        out[:, j, j] = Ginv[:, j] * ds[j]
    return out


def christoffel_table(metric: ArrayLike) -> Array:
    """``T[i, j] = nabla_{X_i} X_j`` in the standard basis (a 6x6x6 array, last axis the
    component): the numerical counterpart of paper Table 1."""
    eye = np.eye(6)
    return np.array([[levi_civita(metric, eye[i], eye[j]) for j in range(6)] for i in range(6)])


def input_covariant_table(metric: ArrayLike, fields: ArrayLike) -> Array:
    """``T[a, b] = nabla_{Y_a} Y_b`` for input fields (columns of ``fields``)."""
    Y = np.asarray(fields, dtype=float)
    m = Y.shape[1]
    return np.array([[levi_civita(metric, Y[:, a], Y[:, b]) for b in range(m)] for a in range(m)])


# --- symbolic tables (sympy), diagonal metric ---------------------------------


def symbolic_metric() -> tuple[sp.Matrix, tuple[sp.Symbol, ...]]:
    """``diag(m1, m2, m3, j1, j2, j3)`` with positive symbols."""
    symbols = sp.symbols("m1 m2 m3 j1 j2 j3", positive=True)
    return sp.diag(*symbols), symbols


def _sym_hat(w: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _sym_ad(xi: sp.Matrix) -> sp.Matrix:
    out = sp.zeros(6, 6)
    out[:3, :3] = _sym_hat(xi[3:, :])
    out[:3, 3:] = _sym_hat(xi[:3, :])
    out[3:, 3:] = _sym_hat(xi[3:, :])
    return out


def symbolic_levi_civita(metric: sp.Matrix, a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    """``nabla_a b`` with exact sympy arithmetic (same formula as :func:`levi_civita`)."""
    bracket = _sym_ad(a) * b
    sym = -metric.inv() * (_sym_ad(a).T * metric * b + _sym_ad(b).T * metric * a)
    return sp.simplify((bracket + sym) / 2)


def symbolic_christoffel_table() -> dict[tuple[int, int], sp.Matrix]:
    """Paper Table 1 symbolically: ``{(i, j): nabla_{X_i} X_j}`` with 1-based indices."""
    G, _ = symbolic_metric()
    eye = sp.eye(6)
    return {
        (i + 1, j + 1): symbolic_levi_civita(G, eye[:, i], eye[:, j])
        for i in range(6)
        for j in range(6)
    }


def symbolic_drag_table() -> dict[int, sp.Matrix]:
    """Paper Table 2 symbolically, from first principles: ``{i: nabla~_{X_i} X_i}`` for
    motion along ``+X_i``, i.e. ``+D_i/G_ii X_i`` (the paper prints the opposite sign)."""
    G, _ = symbolic_metric()
    D = sp.symbols("D1:7", nonnegative=True)
    eye = sp.eye(6)
    return {i + 1: sp.simplify(G.inv() * (D[i] * eye[:, i])) for i in range(6)}


__all__ = [
    "ad_matrix",
    "ad_transpose",
    "christoffel_table",
    "connection_with_drag",
    "drag_acceleration",
    "drag_tensor",
    "geodesic_acceleration",
    "input_covariant_table",
    "levi_civita",
    "symmetric_product",
    "symbolic_christoffel_table",
    "symbolic_drag_table",
]
