"""The search for concatenations of decoupling motions that reach a goal.

A sequence of decoupling families ``F_1 ... F_k`` reaches the displacement ``target``
(4x4, body frame at the start) when there are parameters ``y_i`` with

    target = exp(xi_1) ... exp(xi_k),   xi_i = B_i y_i  (the basis of F_i),

and each ``xi_i`` meets its family's constraints: ``y >= 0`` for a ray, the cone
equations ``y^T Q y = 0`` and the sign conditions ``s xi_j >= 0``.  This is a
nonlinear least-squares problem in ``z = (y_1, ..., y_k)``: the residual is the
pose error of ``target^-1 exp(xi_1)...exp(xi_k)``, position (m) and the chordal
rotation error ``(R - I) / sqrt(2)`` (rad to first order; the same zeros as
``log R``, smooth everywhere, and cheaper), then ``y^T Q y / |y|`` per cone
equation (homogeneous of degree one, so it weighs like a displacement) and
``min(0, s xi_j)`` per sign condition.  Exactness is judged on ``(p, log R)``.

Every sequence of one length, from every start, is solved at once: the problems are
padded to a common size (a padded parameter has no effect, a padded constraint is
zero) and one Levenberg-Marquardt iteration is a handful of numpy operations on the
whole batch, with a forward-difference Jacobian that is one batched residual
evaluation.  The per-call overhead of a general solver, paid per problem and per
iteration, was what made the search slow (about 850 calls of
``scipy.optimize.least_squares``' residual for a three-segment plan, 340 ms).

The method is Marquardt's (damping ``lambda diag(J^T J)``, divided by 3 on success
and multiplied by 4 on failure) inside a trust region (a step moves ``z`` by at most
``STEP_RADIUS (|z_start| + 1)``: without it a near-singular step could leap to a far
zero, exact but slow to fly).  The bounds of rays are kept by projection, with a
parameter held at its bound while the gradient pushes it out.  A start that stalls
far from a zero is dropped.  A first pass with a small penalty on ``|z|`` prefers
short motions among the many exact ones of an under-determined sequence; a second
pass without it polishes to roundoff.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from models.decoupling import DecouplingFamily
from models.se3 import se3_exp, se3_log, so3_log

Array = NDArray[np.float64]
Index = NDArray[np.intp]  # problem numbers of a batch

SEARCH_TOLERANCE = 1e-9  # pose and constraint residual of an exact solution (m and rad)
PENALTY = 1e-3  # weight of |z| in the first pass of an under-determined sequence
PENALTY_ITERATIONS = 30
POLISH_ITERATIONS = 30  # Gauss-Newton converges in ~15 steps from a good start (40 found
# the same plans on 32 sampled goals, and was 20 % slower)
STEP_RADIUS = 1.0  # the most one step may move z, relative to |z_start| + 1
# a start whose cost has fallen by less than STALL_PROGRESS (relative) in each of its
# last STALL_ITERATIONS iterations, with a residual above STALL_RESIDUAL, is dropped
STALL_PROGRESS = 1e-2
STALL_ITERATIONS = 4
STALL_RESIDUAL = 1e-6


@dataclass(frozen=True)
class Candidate:
    """A solution of one sequence: displacements ``xis (k, 6)`` of the families
    ``indices``, its residual norm (m and rad together) and whether it is exact."""

    xis: Array
    indices: tuple[int, ...]
    error: float
    exact: bool

    def same_motions(self, other: Candidate) -> bool:
        """Whether ``other`` has the same displacements (to 1e-6 m and rad)."""
        return self.xis.shape == other.xis.shape and bool(
            np.allclose(self.xis, other.xis, atol=1e-6)
        )


def family_sequences(
    families: Sequence[DecouplingFamily], budget: int, cap: int, needed: int
) -> list[list[int]]:
    """Sequences of family indices, shortest first and within a length the most
    parameters first.  Left out: consecutive repeats of a one-dimensional family (they
    merge into one segment) and sequences with fewer parameters than ``needed`` (the
    dimension of the goal's directions), which generically cannot reach it."""
    out: list[list[int]] = []
    for k in range(1, budget + 1):
        level = []
        for seq in itertools.product(range(len(families)), repeat=k):
            if any(a == b and families[a].dimension == 1 for a, b in itertools.pairwise(seq)):
                continue
            if sum(families[i].dimension for i in seq) < needed:
                continue
            level.append(list(seq))
        level.sort(key=lambda s: -sum(families[i].dimension for i in s))
        out.extend(level)
        if len(out) >= cap:
            break
    if not out and needed > 0:
        # the budget is too small for a generic goal: still try what it allows (the
        # goal may lie in a smaller set, e.g. a product of few motions)
        return family_sequences(families, budget, cap, 0)
    return out[:cap]


def compose(xis: Array) -> Array:
    """``exp(xi_1) ... exp(xi_k)`` of the rows of ``xis`` (4x4)."""
    g = np.eye(4)
    for m in se3_exp(xis):
        g = g @ m
    return g


class SequenceBatch:
    """The least-squares problems of ``S`` sequences of families, padded to ``k``
    segments and ``n`` parameters, evaluated on batches of parameter vectors."""

    def __init__(
        self,
        families: Sequence[DecouplingFamily],
        sequences: Sequence[Sequence[int]],
        target_inverse: Array,
    ) -> None:
        self.sequences = [tuple(s) for s in sequences]
        self.target_inverse = np.asarray(target_inverse, dtype=float)
        S = len(self.sequences)
        k = max(len(s) for s in self.sequences)
        dims = [[families[i].dimension for i in s] for s in self.sequences]
        n = max(sum(d) for d in dims)
        self.segments, self.size = k, n
        self.to_xis = np.zeros((S, n, 6 * k))  # z -> (xi_1, ..., xi_k), block diagonal
        self.lower = np.full((S, n), -np.inf)
        self.active = np.zeros((S, n), dtype=bool)
        self.lengths = np.array([len(s) for s in self.sequences])
        signs: list[list[Array]] = [[] for _ in range(S)]
        # a cone equation as a quadratic form on z, the mask of its segment's
        # parameters (for the norm) and a scale
        quads: list[list[tuple[Array, Array, float]]] = [[] for _ in range(S)]
        for s, seq in enumerate(self.sequences):
            offset = 0
            for seg, idx in enumerate(seq):
                f = families[idx]
                block = slice(offset, offset + f.dimension)
                self.to_xis[s, block, 6 * seg : 6 * seg + 6] = f.basis.T
                self.active[s, block] = True
                if f.kind == "ray":
                    self.lower[s, offset] = 0.0
                for i, sign in f.sign_conditions:
                    signs[s].append(sign * self.to_xis[s, :, 6 * seg + i])
                for Q in f.equations:
                    full = np.zeros((n, n))
                    full[block, block] = Q
                    mask = np.zeros(n)
                    mask[block] = 1.0
                    quads[s].append((full, mask, max(1.0, float(np.abs(Q).max()))))
                offset += f.dimension
        c1 = max((len(x) for x in signs), default=0)
        c2 = max((len(x) for x in quads), default=0)
        self.sign_rows = np.zeros((S, c1, n))
        self.quad_forms = np.zeros((S, c2, n, n))
        self.quad_masks = np.zeros((S, c2, n))
        self.quad_scales = np.ones((S, c2))
        for s in range(S):
            for j, row in enumerate(signs[s]):
                self.sign_rows[s, j] = row
            for j, (full, mask, scale) in enumerate(quads[s]):
                self.quad_forms[s, j], self.quad_masks[s, j], self.quad_scales[s, j] = (
                    full,
                    mask,
                    scale,
                )
        self.constraints = c1 + c2

    def xis(self, z: Array, pid: Index) -> Array:
        """``(P, R, k, 6)`` displacements of parameters ``z (P, R, n)`` of problems ``pid (P,)``."""
        out = np.einsum("prn,pnm->prm", z, self.to_xis[pid])
        return out.reshape(z.shape[0], z.shape[1], self.segments, 6)

    def residuals(self, z: Array, pid: Index, *, chordal: bool = False) -> Array:
        """``(P, R, 6 + c)`` residuals of ``z (P, R, n)``: pose error (m, rad), then
        the sign conditions and the cone equations of problem ``pid[p]``.

        With ``chordal`` the rotation error is ``(R - I) / sqrt(2)`` (9 entries, norm
        ``2 sin(theta / 2)``) instead of ``log R``: the same zeros, smooth everywhere
        and cheaper; the search descends on it and judges exactness on ``log R``."""
        P, R, _ = z.shape
        exps = se3_exp(self.xis(z, pid))  # (P, R, k, 4, 4)
        g = self.target_inverse @ exps[:, :, 0]
        for seg in range(1, self.segments):
            g = g @ exps[:, :, seg]
        if chordal:
            rotation = (g[..., :3, :3] - np.eye(3)).reshape(P, R, 9) * np.sqrt(0.5)
        else:
            rotation = so3_log(g[..., :3, :3].reshape(-1, 3, 3)).reshape(P, R, 3)
        parts = [g[..., :3, 3], rotation]
        if self.sign_rows.shape[1]:
            parts.append(np.minimum(0.0, np.einsum("prn,pcn->prc", z, self.sign_rows[pid])))
        if self.quad_forms.shape[1]:
            forms = np.einsum("prn,pcnm,prm->prc", z, self.quad_forms[pid], z)
            norms = np.sqrt(np.einsum("prn,pcn->prc", z * z, self.quad_masks[pid]) + 1e-24)
            parts.append(forms / norms / self.quad_scales[pid][:, None, :])
        return np.concatenate(parts, axis=-1)


def _evaluate(batch: SequenceBatch, z: Array, pid: Index) -> tuple[Array, Array]:
    """Residuals ``(P, m)`` (chordal rotation error) and forward-difference Jacobians
    ``(P, m, n)`` at ``z (P, n)``, in one batched evaluation.  Forward steps stay
    feasible at a lower bound; their ``1e-6`` relative error only slows Gauss-Newton
    from quadratic to a linear rate of about ``1e-6`` near a zero residual."""
    P, n = z.shape
    h = 1e-7 * np.maximum(1.0, np.abs(z))
    rows = np.concatenate([z[:, None, :], z[:, None, :] + np.eye(n) * h[:, None, :]], axis=1)
    r = batch.residuals(rows, pid, chordal=True)
    J = (r[:, 1:] - r[:, :1]) / h[:, :, None]
    return r[:, 0], np.swapaxes(J, 1, 2)


def _levenberg_marquardt(
    batch: SequenceBatch,
    z: Array,
    pid: Index,
    weight: Array,
    iterations: int,
) -> Array:
    """Minimise ``|r(z)|^2 + weight^2 |z|^2`` for every problem of the batch from ``z (P, n)``."""
    P, n = z.shape
    lower = batch.lower[pid]
    active = batch.active[pid]
    w2 = (weight**2)[:, None]
    r, J = _evaluate(batch, z, pid)
    cost = np.einsum("pm,pm->p", r, r) + weight**2 * np.einsum("pn,pn->p", z, z)
    lam = np.full(P, 1e-3)
    live = np.ones(P, dtype=bool)
    stalled = np.zeros(P, dtype=int)
    radius_base = np.sqrt(np.einsum("pn,pn->p", z, z)) + 1.0
    eye = np.eye(n)
    for _ in range(iterations):
        idx = np.flatnonzero(live)
        if idx.size == 0:
            break
        Ji, ri, zi = J[idx], r[idx], z[idx]
        A = np.einsum("pmi,pmj->pij", Ji, Ji) + w2[idx, :, None] * eye
        grad = np.einsum("pmi,pm->pi", Ji, ri) + w2[idx] * zi
        # free: a real parameter not held at its bound by a gradient pushing it out
        free = active[idx] & ~((zi <= lower[idx]) & (grad > 0.0))
        diag = np.einsum("pii->pi", A)
        floor = 1e-12 * np.maximum(diag.max(axis=1, keepdims=True), 1e-300)
        damped = A + (lam[idx, None] * np.maximum(diag, floor))[:, :, None] * eye
        fixed = ~free
        damped = (
            np.where(fixed[:, :, None] | fixed[:, None, :], 0.0, damped) + fixed[:, :, None] * eye
        )
        rhs = np.where(free, -grad, 0.0)
        try:
            step = np.linalg.solve(damped, rhs[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            step = np.zeros_like(rhs)
            for j, (a, b) in enumerate(zip(damped, rhs, strict=True)):
                step[j] = np.linalg.lstsq(a, b, rcond=None)[0]
        # a trust region on top of the damping: a near-singular Gauss-Newton step can
        # leap to a far zero (rotations of a hundred radians) that is exact but slow
        length = np.sqrt(np.einsum("pn,pn->p", step, step))
        radius = STEP_RADIUS * radius_base[idx]
        step = step * np.minimum(1.0, radius / np.maximum(length, 1e-300))[:, None]
        trial = np.maximum(zi + step, lower[idx])
        r_t, J_t = _evaluate(batch, trial, pid[idx])
        cost_t = np.einsum("pm,pm->p", r_t, r_t) + (weight[idx] ** 2) * np.einsum(
            "pn,pn->p", trial, trial
        )
        accept = np.isfinite(cost_t) & (cost_t < cost[idx])
        progress = np.where(accept, (cost[idx] - cost_t) / np.maximum(cost[idx], 1e-300), 0.0)
        stalled[idx] = np.where(progress < STALL_PROGRESS, stalled[idx] + 1, 0)
        acc = idx[accept]
        z[acc], r[acc], J[acc], cost[acc] = trial[accept], r_t[accept], J_t[accept], cost_t[accept]
        lam[idx] = np.where(accept, np.maximum(lam[idx] / 3.0, 1e-12), lam[idx] * 4.0)
        moved = np.linalg.norm(trial - zi, axis=1)
        # stop: exact (unpenalised), a vanishing step, or a damping that no step passes
        residual = np.sqrt(np.einsum("pm,pm->p", r[idx], r[idx]))
        stop = (lam[idx] > 1e10) | (moved <= 1e-15 * (1.0 + np.linalg.norm(zi, axis=1)))
        stop |= (weight[idx] == 0.0) & (residual <= 1e-2 * SEARCH_TOLERANCE)
        # a start that has stopped making progress far from a zero is in the basin of
        # a non-zero minimum (or, penalised, at its minimum): other starts do better
        stop |= (stalled[idx] >= STALL_ITERATIONS) & (residual > STALL_RESIDUAL)
        live[idx[stop]] = False
    return z


def solve_sequences(
    families: Sequence[DecouplingFamily],
    sequences: Sequence[Sequence[int]],
    target_inverse: Array,
    rng: np.random.Generator,
    starts: int,
    scale: tuple[float, float],
    needed: int,
) -> list[Candidate]:
    """Solve every sequence from ``starts`` random starts (twice as many for a sequence
    with more parameters than ``needed``: its exact solutions form a continuum, and
    more starts find shorter ones) and one first-order start; returns the distinct
    exact solutions of each sequence, or its closest one when none is exact.

    ``scale`` is the size of the goal's displacement, translation (m) and rotation
    (rad): a start draws each segment's displacement with about ``scale / sqrt(k)``
    in each part and projects it on the segment's family, so that a rotation starts
    at a sensible angle even when the goal is far away."""
    batch = SequenceBatch(families, sequences, target_inverse)
    S, k = len(batch.sequences), batch.segments
    dof = batch.active.sum(axis=1)
    pid = np.repeat(np.arange(S), np.where(dof > needed, 2 * starts, starts))
    size = np.repeat(np.asarray(scale, dtype=float), 3)  # (6,)
    xis = rng.standard_normal((pid.size, k, 6)) * size / np.sqrt(batch.lengths[pid])[:, None, None]
    z = np.einsum("pnm,pm->pn", batch.to_xis[pid], xis.reshape(pid.size, 6 * k))
    z = np.where(np.isfinite(batch.lower[pid]), np.abs(z), z) * batch.active[pid]
    # one more start per sequence, the first-order one: exp(xi_1)...exp(xi_k) is
    # exp(xi_1 + ... + xi_k) to first order, so the least-norm z whose displacements
    # sum to the goal's screw starts near the short solutions of a nearby goal
    screw = se3_log(np.linalg.inv(batch.target_inverse))
    sums = batch.to_xis.reshape(S, -1, k, 6).sum(axis=2)  # (S, n, 6): z -> sum of xi
    linear = np.stack([np.linalg.lstsq(m.T, screw, rcond=None)[0] for m in sums])
    linear = np.where(np.isfinite(batch.lower), np.maximum(linear, 0.0), linear)
    pid = np.concatenate([np.arange(S), pid])
    z = np.vstack([linear * batch.active, z])
    # more unknowns than the goal has directions: first prefer short motions
    weight = np.where(dof[pid] > needed, PENALTY, 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if np.any(weight > 0):
            z = _levenberg_marquardt(batch, z, pid, weight, PENALTY_ITERATIONS)
        z = _levenberg_marquardt(batch, z, pid, np.zeros(pid.size), POLISH_ITERATIONS)
        r = batch.residuals(z[:, None, :], pid)[:, 0]
    xis = batch.xis(z[:, None, :], pid)[:, 0]
    pose = np.linalg.norm(r[:, :6], axis=1)
    constraint = np.linalg.norm(r[:, 6:], axis=1) if r.shape[1] > 6 else np.zeros(pid.size)
    out: list[Candidate] = []
    for s, seq in enumerate(batch.sequences):
        k = len(seq)
        mine = np.flatnonzero(pid == s)
        kept: list[Candidate] = []
        for p in mine[np.argsort(pose[mine] + constraint[mine], kind="stable")]:
            if not (np.isfinite(pose[p]) and np.isfinite(constraint[p])):
                continue
            exact = bool(pose[p] <= SEARCH_TOLERANCE and constraint[p] <= SEARCH_TOLERANCE)
            cand = Candidate(xis[p, :k].copy(), seq, float(pose[p] + constraint[p]), exact)
            if kept and not exact:
                break  # the closest inexact one is kept only when there is no exact one
            if any(c.same_motions(cand) for c in kept):
                continue
            kept.append(cand)
        out.extend(kept)
    return out
