"""The tracking design's inner loops, compiled by numba: the backward Riccati sweep of
:func:`tracking.lqr.riccati_sweep`, the zero-order hold of
:func:`tracking.linearisation.zero_order_hold` and the gain compression of
:func:`tracking.lqr.compress_gains`.

A sweep is a long chain of small dense products (12 x 12 states or fewer on the
reachable subspace, one to six inputs): as a plain numpy loop each of its nine
operations costs a few microseconds of call overhead and almost nothing of
arithmetic, 25 to 40 us a step (44 to 73 ms for 1800 steps on this shared machine).
Compiled, the same arithmetic takes about 1.6 us a step (3 ms), which is what makes
the issue's 30 ms for a 90 s reference possible.  The sweep's loops are written out by
hand (rather than ``@`` and ``np.linalg.solve`` inside numba) because they compile in
half the time and need no LAPACK; ``S`` is symmetric positive definite (``R > 0``),
so a Cholesky factorisation solves for the gain.

``cache=True`` keeps the machine code in ``__pycache__`` beside this file (or numba's
user-wide cache where that is not writable): a process loads it in about 0.4 s, and
only the first process on a machine compiles it (about 4 s).  The module is imported
on the first sweep, so processes that design no gains never pay for numba.
``nogil=True``: threads of the service sweep in parallel.

The ZOH is the same story: a batched numpy product of 1961 matrices of 12 x 12 costs
about 1.5 us a matrix, almost all of it per-matrix overhead, and the exponential
needs a dozen such products.

The numpy versions stay the definitions (:func:`tracking.lqr.riccati_sweep_numpy`,
:func:`tracking.linearisation.zero_order_hold_numpy`, the loop in the tests), and the
tests compare them.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


# the kernels' helpers are inlined at numba's level: one machine-code loop, as when they
# were written out in it
@numba.njit(cache=True, nogil=True, inline="always")
def _cholesky_solve(S: Array, rhs: Array, L: Array, K: Array) -> None:  # pragma: no cover
    """``K = S^-1 rhs`` by ``S = L L^T`` (``S`` symmetric positive definite, m x m;
    ``L``'s lower triangle is written), column by column."""
    m, n = rhs.shape
    for i in range(m):  # S = L L^T
        for j in range(i + 1):
            s = S[i, j]
            for r in range(j):
                s -= L[i, r] * L[j, r]
            if i == j:
                L[i, i] = np.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for c in range(n):  # K = L^-T L^-1 rhs
        for i in range(m):
            s = rhs[i, c]
            for r in range(i):
                s -= L[i, r] * K[r, c]
            K[i, c] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = K[i, c]
            for r in range(i + 1, m):
                s -= L[r, i] * K[r, c]
            K[i, c] = s / L[i, i]


@numba.njit(cache=True, nogil=True)
def riccati_sweep_compiled(
    Phi: Array, Gamma: Array, h: Array, Q: Array, R: Array, terminal: Array
) -> tuple[Array, Array]:  # pragma: no cover - compiled; checked against the numpy loop
    """``Phi (N, n, n)``, ``Gamma (N, n, m)``, steps ``h (N,)`` (s), state weight ``Q``
    (n x n, per second), control weight's diagonal ``R (m,)`` (per second), terminal
    cost-to-go (n x n): the gains ``K (N, m, n)`` and ``P_0``, as the numpy loop."""
    n_steps, n, m = Gamma.shape
    gains = np.empty((n_steps, m, n))
    P = terminal.copy()
    PF = np.empty((n, n))
    PG = np.empty((n, m))
    S = np.empty((m, m))
    rhs = np.empty((m, n))
    L = np.zeros((m, m))
    K = np.empty((m, n))
    D = np.empty((n, n))
    for k in range(n_steps - 1, -1, -1):
        F = Phi[k]
        G = Gamma[k]
        for i in range(n):  # PF = P F, PG = P G
            for j in range(n):
                s = 0.0
                for r in range(n):
                    s += P[i, r] * F[r, j]
                PF[i, j] = s
            for j in range(m):
                s = 0.0
                for r in range(n):
                    s += P[i, r] * G[r, j]
                PG[i, j] = s
        for i in range(m):  # S = G^T P G + R h, rhs = G^T P F
            for j in range(m):
                s = 0.0
                for r in range(n):
                    s += G[r, i] * PG[r, j]
                S[i, j] = s
            S[i, i] += R[i] * h[k]
            for j in range(n):
                s = 0.0
                for r in range(n):
                    s += PG[r, i] * F[r, j]
                rhs[i, j] = s
        _cholesky_solve(S, rhs, L, K)
        for i in range(n):  # D = P F - P G K
            for j in range(n):
                s = PF[i, j]
                for r in range(m):
                    s -= PG[i, r] * K[r, j]
                D[i, j] = s
        for i in range(n):  # P = F^T D + Q h, symmetrised
            for j in range(n):
                s = 0.0
                for r in range(n):
                    s += F[r, i] * D[r, j]
                P[i, j] = s + Q[i, j] * h[k]
        for i in range(n):
            for j in range(i + 1, n):
                a = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = a
                P[j, i] = a
        gains[k] = K
    return gains, P


@numba.njit(cache=True, nogil=True)
def _matmul(a: Array, b: Array, out: Array) -> None:  # pragma: no cover - compiled
    # BLAS through numba: 0.8 us for 12 x 12, against 2 us for the loops written out
    np.dot(a, b, out)


@numba.njit(cache=True, nogil=True, inline="always")
def _halvings(A: Array, B: Array, h: float) -> int:  # pragma: no cover - compiled
    """The fewest halvings ``s`` that bring the 1-norm (largest column sum) of
    ``[A, B] h`` to 1/2."""
    n, m = B.shape
    norm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(A[i, j])
        norm = max(norm, col * h)
    for j in range(m):
        col = 0.0
        for i in range(n):
            col += abs(B[i, j])
        norm = max(norm, col * h)
    s = 0
    while norm > 0.5:
        norm *= 0.5
        s += 1
    return s


@numba.njit(cache=True, nogil=True, inline="always")
def _taylor_exp(powers: Any, c: Array, T: Array, G: Array) -> None:  # pragma: no cover
    """``T = exp(X)`` to degree 12, from ``powers = (X, X^2, X^3, X^4)`` and ``c[k] =
    1 / k!``: ``((c12 X4 + G2) X4 + G1) X4 + G0``, ``G_j = sum_i c_{4j+i} X^i``, i < 4
    (``G``: work)."""
    X, X2, X3, X4 = powers
    n = X.shape[0]
    for i in range(n):
        for j in range(n):
            T[i, j] = c[12] if i == j else 0.0
    for first in (8, 4, 0):
        _matmul(T, X4, G)
        for i in range(n):
            for j in range(n):
                T[i, j] = (
                    G[i, j]
                    + (c[first] if i == j else 0.0)
                    + c[first + 1] * X[i, j]
                    + c[first + 2] * X2[i, j]
                    + c[first + 3] * X3[i, j]
                )


@numba.njit(cache=True, nogil=True, inline="always")
def _taylor_phi1(powers: Any, Y: Array, c: Array, work: Any) -> None:  # pragma: no cover
    """``Z = phi_1(X) Y = sum_k X^k Y / (k + 1)!``, k = 0..12, the groups of
    :func:`_taylor_exp` applied to ``Y``; ``work = (XY (4, n, m), Z, TZ)``."""
    X, X2, X3, X4 = powers
    XY, Z, TZ = work
    n, m = Y.shape
    for i in range(n):
        for j in range(m):
            XY[0, i, j] = Y[i, j]
    _matmul(X, Y, XY[1])
    _matmul(X2, Y, XY[2])
    _matmul(X3, Y, XY[3])
    for i in range(n):
        for j in range(m):
            Z[i, j] = c[13] * XY[0, i, j]
    for first in (8, 4, 0):
        _matmul(X4, Z, TZ)
        for i in range(n):
            for j in range(m):
                Z[i, j] = (
                    TZ[i, j]
                    + c[first + 1] * XY[0, i, j]
                    + c[first + 2] * XY[1, i, j]
                    + c[first + 3] * XY[2, i, j]
                    + c[first + 4] * XY[3, i, j]
                )


@numba.njit(cache=True, nogil=True)
def zero_order_hold_compiled(
    A: Array, B: Array, h: Array
) -> tuple[Array, Array]:  # pragma: no cover - compiled; checked against expm
    """``Phi (N, n, n)`` and ``Gamma (N, n, m)`` of ``exp([[A, B], [0, 0]] h)``, step by
    step: ``X = A h / 2^s``, ``Y = B h / 2^s`` with ``s`` the fewest halvings that bring
    the block's 1-norm to 1/2; ``exp(X)`` and ``phi_1(X) Y`` as degree-12 Taylor
    polynomials in Paterson and Stockmeyer's form (in ``X^4``); then ``s`` doublings
    ``Gamma <- (Phi + I) Gamma``, ``Phi <- Phi^2``."""
    N, n, m = B.shape
    Phi = np.empty((N, n, n))
    Gamma = np.empty((N, n, m))
    X = np.empty((n, n))
    Y = np.empty((n, m))
    X2 = np.empty((n, n))
    X3 = np.empty((n, n))
    X4 = np.empty((n, n))
    T = np.empty((n, n))
    G = np.empty((n, n))
    XY = np.empty((4, n, m))
    Z = np.empty((n, m))
    TZ = np.empty((n, m))
    c = np.empty(14)  # 1 / k!
    c[0] = 1.0
    for k in range(1, 14):
        c[k] = c[k - 1] / k
    for q in range(N):
        s = _halvings(A[q], B[q], h[q])
        scale = h[q] / 2.0**s
        for i in range(n):
            for j in range(n):
                X[i, j] = A[q, i, j] * scale
            for j in range(m):
                Y[i, j] = B[q, i, j] * scale
        _matmul(X, X, X2)
        _matmul(X2, X, X3)
        _matmul(X2, X2, X4)
        powers = (X, X2, X3, X4)
        _taylor_exp(powers, c, T, G)
        _taylor_phi1(powers, Y, c, (XY, Z, TZ))
        for _ in range(s):
            _matmul(T, Z, TZ)
            for i in range(n):
                for j in range(m):
                    Z[i, j] += TZ[i, j]
            _matmul(T, T, G)
            T[:, :] = G
        Phi[q] = T
        Gamma[q] = Z
    return Phi, Gamma


@numba.njit(cache=True, nogil=True)
def compress_gains_compiled(flat: Array, change: float) -> NDArray[np.int64]:  # pragma: no cover
    """Indices kept by :func:`tracking.lqr.compress_gains` (``flat``: one gain a row)."""
    N, width = flat.shape
    keep = np.empty(N, dtype=np.int64)
    keep[0] = 0
    count = 1
    last = 0
    size = 0.0
    for j in range(width):
        size += flat[0, j] ** 2
    bound = change * max(np.sqrt(size), 1e-12)
    for q in range(1, N):
        d = 0.0
        for j in range(width):
            d += (flat[q, j] - flat[last, j]) ** 2
        if np.sqrt(d) > bound:
            keep[count] = q
            count += 1
            last = q
            size = 0.0
            for j in range(width):
                size += flat[q, j] ** 2
            bound = change * max(np.sqrt(size), 1e-12)
    return keep[:count]


def warm_up() -> None:
    """Compile (or load from the cache) every kernel once, on tiny inputs: the container
    image calls this at build time, so that its first request does not wait for
    numba."""
    n, m = 2, 1
    A = np.zeros((1, n, n))
    B = np.ones((1, n, m))
    h = np.full(1, 0.05)
    Phi, Gamma = zero_order_hold_compiled(A, B, h)
    riccati_sweep_compiled(Phi, Gamma, h, np.eye(n), np.ones(m), np.eye(n))
    compress_gains_compiled(np.ones((2, 3)), 0.02)
    # the compiled closed-loop flights' integrator too (about 7 s to compile, once)
    from tracking.flight_integrator import warm_up as warm_up_flights

    warm_up_flights()
