"""FATROP's goal reduction: the goal rows' Jacobian reduced onto the free variables of
the collocation NLP, and the goal conditions no control moves to first order.

Why: goal conditions the inputs cannot move (the out-of-plane states of a planar
manoeuvre, the lateral states of a pure surge; symmetry keeps them at the goal) are
linear combinations of the start and dynamics equations at every point.  As equations
they make the equality Jacobian rank deficient (LICQ fails); IPOPT copes, FATROP keeps a
large regularisation and stalls.  So for FATROP the rows that vanish here at the
initial guess are handed over as rows without bounds (``ocp.nlp``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from models.dynamics import STATE_SIZE

Array = NDArray[np.float64]

NX = STATE_SIZE
DEPENDENT_TOLERANCE = 1e-9  # a goal row's reduced Jacobian against its terms: zero below


def zero_rows(reduced: tuple[Array, Array] | None) -> tuple[int, ...]:
    """Rows of a reduced Jacobian ``(M, magnitude)`` that vanish, to
    ``DEPENDENT_TOLERANCE`` against the terms each entry is the sum of (``()`` for
    ``None``).  Only zero rows, not rows that are combinations of others: a test of
    those would confuse the exponentially growing sensitivities of an unstable motion
    with dependence."""
    if reduced is None:
        return ()
    M, magnitude = reduced
    size = np.max(np.abs(M), axis=1)
    scale = np.max(magnitude, axis=1)
    return tuple(int(i) for i in np.flatnonzero(size <= DEPENDENT_TOLERANCE * scale))


class GoalReduction:
    """The stage-wise reduction of one NLP's goal rows.

    Parameters
    ----------
    stage : casadi.Function
        One collocation stage ``(x, xc, u, h, current_ned) -> (residual, x_end)``.
    stage_inputs : tuple
        Its inputs over all N stages, as expressions of the NLP's ``x`` and ``p``.
    goal_residual, final_state : casadi.MX
        The goal conditions and the grid state ``x_N`` they are imposed on.
    nlp : dict of casadi.MX
        The NLP as Opti baked it; its variable and parameter vectors ``"x"`` and
        ``"p"`` are the arguments of the reduction.
    control_scale : casadi.MX
        The controls' scale (a parameter).
    intervals, free_horizon
        N, and whether ``T_0`` is a variable (its column then comes last).
    """

    def __init__(
        self,
        stage: ca.Function,
        stage_inputs: tuple[Any, ...],
        goal_residual: ca.MX,
        final_state: ca.MX,
        nlp: dict[str, ca.MX],
        control_scale: ca.MX,
        *,
        intervals: int,
        free_horizon: bool,
    ) -> None:
        self._stage = stage
        self._stage_inputs = stage_inputs
        self._goal_residual = goal_residual
        self._final_state = final_state
        self._nlp_x, self._nlp_p = nlp["x"], nlp["p"]
        self._control_scale = control_scale
        self.intervals = intervals
        self.free_horizon = free_horizon
        self.rows = int(goal_residual.numel())
        self.controls = int(stage.size1_in(2))
        self.degree = int(stage.size2_in(1))
        # (buffer, evaluate) of the blocks' function, and d x_k+1 / d (x_k, X_k), constant
        self._call: Any = None
        self._end_map: tuple[Array, Array] | None = None
        self._out: list[Array] = []  # its outputs, written in place

    @property
    def built(self) -> bool:
        return self._call is not None

    def jacobian(self, x: Array, p: Array) -> tuple[Array, Array] | None:
        """The goal rows' Jacobian with respect to the free variables, the other
        equations eliminated, at the point ``x``, and the sum of the absolute values of
        the terms each entry is the sum of (the scale a zero is judged against: an
        unstable motion makes some entries grow like ``exp(lambda T)``, 1e12 over a 30 s
        depth change).  Columns: the scaled controls ``w_k`` stage by stage (``N m``),
        then ``T_0`` for a free horizon.  ``None`` where a stage's collocation equations
        are singular in its collocation states.

        Computed stage-wise by the adjoint of the collocation recursion (3.4 and 7.5 ms
        at N = 100 and 200), not by a sparse LU of the whole equality Jacobian (14 and
        36 ms, a tenth of a warm FATROP solve; ``tests/ocp/test_goal_reduction.py`` keeps
        it as the reference): per stage ``R(x_k, X_k, sigma_k, h) = 0`` (the
        collocation equations) and ``x_k+1 = E_x x_k + E_c X_k``; with
        ``W_k = E_c R_X^-1`` the adjoint of the goal rows runs back as
        ``lambda_N = dG/dx_N``, ``mu_k = -lambda_k+1 W_k``,
        ``lambda_k = lambda_k+1 E_x + mu_k R_x``, and the reduced row is
        ``mu_k R_sigma diag(scale)`` for ``w_k`` and ``sum_k mu_k R_h / N`` for ``T_0``.
        The previous controls of rate bounds enter no equality but their copies, so they
        do not appear.  Evaluates into this object's buffers: not thread-safe (the NLP
        calls it under its lock)."""
        if self._call is None:
            self.build()
        assert self._end_map is not None
        N, m, G = self.intervals, self.controls, self.rows
        nc = NX * self.degree
        # evaluated into numpy arrays (a dense DM's conversion costs 14 ms at N = 100)
        buffer, evaluate = self._call
        args = [np.ascontiguousarray(a, dtype=np.float64) for a in (x, p)]
        for i, a in enumerate(args):
            buffer.set_arg(i, a.data)
        evaluate()
        blocks, goal_x, scale = self._out
        # (N, 13 d, 13 + 13 d + m + 1): per stage d R / d (x_k, vec X_k, sigma_k, h); the
        # output is column-major (13 d, N (13 + 13 d + m + 1))
        R = blocks.reshape((nc, -1, N), order="F").transpose(2, 0, 1)
        R_x, R_X = R[:, :, :NX], R[:, :, NX : NX + nc]
        R_u, R_h = R[:, :, NX + nc : NX + nc + m], R[:, :, -1]
        E_x, E_c = self._end_map
        try:
            W = np.linalg.solve(np.swapaxes(R_X, 1, 2), np.broadcast_to(E_c.T, (N, nc, NX)))
        except np.linalg.LinAlgError:  # a singular collocation block: no reduction
            return None
        W = np.swapaxes(W, 1, 2)  # (N, 13, 13 d): E_c R_X^-1
        A = E_x[None] - W @ R_x  # d x_k+1 / d x_k
        lam = np.empty((N, G, NX))  # lambda_k+1
        lam[N - 1] = goal_x.reshape((G, NX), order="F")
        for k in range(N - 1, 0, -1):
            lam[k - 1] = lam[k] @ A[k]
        mu = -lam @ W  # (N, 12, 13 d)
        M_u = (mu @ R_u) * scale  # (N, 12, m): d sigma = scale d w
        mag_u = (np.abs(mu) @ np.abs(R_u)) * scale
        columns = [M_u.transpose(1, 0, 2).reshape(G, N * m)]
        magnitudes = [mag_u.transpose(1, 0, 2).reshape(G, N * m)]
        if self.free_horizon:
            columns.append(np.einsum("kgc,kc->g", mu, R_h)[:, None] / N)
            magnitudes.append(np.einsum("kgc,kc->g", np.abs(mu), np.abs(R_h))[:, None] / N)
        M, magnitude = np.hstack(columns), np.hstack(magnitudes)
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(magnitude))):
            return None
        return M, magnitude

    def build(self) -> None:
        """The function of :meth:`jacobian`: the collocation equations' Jacobians of
        every stage (the stage function mapped over N), the goal rows' Jacobian in
        ``x_N``, and the control scale; and the (constant) end map."""
        stage, (x, xc, sigma, h, current) = self._stage, self._stage_inputs
        xs, xcs, us, hs, cs = (stage.sx_in(i) for i in range(5))
        residual, x_end = stage(xs, xcs, us, hs, cs)
        wrt = ca.vertcat(xs, ca.vec(xcs), us, hs)
        jac = ca.Function("stage_jacobian", [xs, xcs, us, hs, cs], [ca.jacobian(residual, wrt)])
        end = ca.Function("end_map", [xs, xcs], [ca.jacobian(x_end, ca.vertcat(xs, ca.vec(xcs)))])
        E = np.asarray(end(np.zeros(NX), np.zeros(xcs.shape)), float)
        self._end_map = (E[:, :NX], E[:, NX:])
        N = self.intervals
        blocks = jac.map(N)(x, xc, sigma, h, current)
        goal_x = ca.jacobian(self._goal_residual, self._final_state)
        function = ca.Function(
            "reduction_blocks",
            [self._nlp_x, self._nlp_p],
            [ca.densify(blocks), ca.densify(goal_x), ca.densify(self._control_scale)],
        )
        self._call = function.buffer()
        self._out = [np.zeros(function.nnz_out(i)) for i in range(3)]
        for i, out in enumerate(self._out):
            self._call[0].set_res(i, out.data)


__all__ = ["DEPENDENT_TOLERANCE", "GoalReduction", "zero_rows"]
