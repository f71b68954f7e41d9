"""The goal rows' reduced Jacobian (``CollocationNLP.reduced_goal_jacobian``), computed
stage-wise by an adjoint recursion, against an independent computation: one sparse LU
of the whole equality Jacobian of the NLP, ``M = G_F - G_Z E_Z^-1 E_F`` (the earlier
implementation).  Both at the initial guess (where symmetry makes rows vanish) and at
a random point near it (where nothing is symmetric)."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.linalg

from ocp.options import RefineOptions
from ocp.problem import PathLimits
from tests.ocp.test_collocation import surge
from tests.ocp.test_fatrop import (
    _names,
    depth_change,
    fully_actuated,
    nlp_at_guess,
    time_optimal_surge,
    turnaround,
)

# Agreement, relative to the largest term of each goal row (or, for a row whose terms
# all vanish exactly, to 1e-12 of the largest term of any row: the LU leaves rounding
# there).  Both are exact up to rounding, but rounding grows with the sensitivities of
# an unstable motion: at the symmetric guesses they stay moderate (measured 1e-14 to
# 7e-11 apart) except on the depth change's 30 s (5e13, 7.5e-6 apart); at the random
# points they reach 1e12 to 1e14 (up to 1e-7 apart).
AGREEMENT_RTOL = 1e-9
UNSTABLE_AGREEMENT_RTOL = 1e-4
ZERO_ROW_FLOOR = 1e-12


def sparse_reduction(nlp, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """M by a sparse LU of the equality Jacobian, columns ordered as
    ``reduced_goal_jacobian`` orders them (controls stage by stage, then T_0)."""
    jac = ca.Function(
        "jac_g", [nlp.nlp["x"], nlp.nlp["p"]], [ca.jacobian(nlp.nlp["g"], nlp.nlp["x"])]
    )
    J = scipy.sparse.csc_matrix(jac(x, p).sparse())
    lay = nlp._layout
    free = [lay["controls"].T.reshape(-1)]
    determined = [lay["states"].reshape(-1), lay["collocation"].reshape(-1)]
    if nlp.free_horizon:
        free.append(lay["horizon"].reshape(-1)[:1])
        determined.append(lay["horizon"].reshape(-1)[1:])
    if nlp.rate_limited:
        determined.append(lay["previous_controls"].reshape(-1))
    F, Z = np.concatenate(free), np.sort(np.concatenate(determined))
    goal = set(nlp.goal_rows.tolist())
    others = [i for i, e in enumerate(nlp.equality) if e and i not in goal]
    assert len(others) == len(Z) and len(F) + len(Z) == nlp.nx
    E, G = J[others].tocsc(), J[nlp.goal_rows].tocsc()
    lu = scipy.sparse.linalg.splu(E[:, Z].tocsc())
    Y = lu.solve(np.asarray(G[:, Z].todense()).T, trans="T")
    return np.asarray(G[:, F].todense()) - np.asarray((E[:, F].T @ Y).T)


PROBLEMS = [
    ("surge", surge(bound=50.0), RefineOptions(intervals=12, solver="fatrop")),
    ("turn-around", turnaround(), RefineOptions(intervals=12, solver="fatrop")),
    (
        "turn-around, Legendre, in a current",
        replace(turnaround(), plant=turnaround().plant.with_current([0.1, -0.2, 0.05])),
        RefineOptions(intervals=10, scheme="legendre", solver="fatrop"),
    ),
    (
        "depth change in a band",
        depth_change(),
        RefineOptions(intervals=12, solver="fatrop"),
    ),
    ("fully actuated", fully_actuated(turnaround()), RefineOptions(intervals=8, solver="fatrop")),
    (
        "rate-bounded surge",
        surge(limits=PathLimits(max_control_rates=(2.0,))),
        RefineOptions(intervals=12, solver="fatrop"),
    ),
    (
        "time-optimal surge (free horizon)",
        time_optimal_surge(),
        RefineOptions(intervals=12, degree=2, solver="fatrop"),
    ),
]


@pytest.mark.parametrize("name, problem, options", PROBLEMS, ids=[p[0] for p in PROBLEMS])
def test_stagewise_reduction_matches_the_sparse_lu(name, problem, options):
    nlp, x0, p = nlp_at_guess(problem, options)
    rng = np.random.default_rng(7)
    perturbed = x0 + 1e-2 * rng.standard_normal(x0.shape)
    well_conditioned = AGREEMENT_RTOL if not name.startswith("depth") else UNSTABLE_AGREEMENT_RTOL
    for x, tolerance in ((x0, well_conditioned), (perturbed, UNSTABLE_AGREEMENT_RTOL)):
        reduced = nlp.reduced_goal_jacobian(x, p)
        assert reduced is not None, name
        M, magnitude = reduced
        reference = sparse_reduction(nlp, x, p)
        assert M.shape == reference.shape
        scale = np.maximum(
            np.max(magnitude, axis=1, keepdims=True), ZERO_ROW_FLOOR * np.max(magnitude)
        )
        error = float(np.max(np.abs(M - reference) / scale))
        assert error < tolerance, (name, error)


def test_away_from_the_plane_only_the_decoupled_roll_rate_stays_dependent():
    """At the symmetric guess of the planar turn six goal rows are dependent; at a
    random point only the roll rate is: REMUS (paper model) is axisymmetric
    (m2 = m3, j2 = j3) with C_G = C_B and W = B, so ``j1 dp/dt`` is its own drag alone
    and nothing reaches ``p``; the other five were a property of the symmetric point."""
    problem = turnaround()
    G = problem.vehicle.metric
    assert problem.vehicle.is_diagonal and G[1, 1] == G[2, 2] and G[4, 4] == G[5, 5]
    assert not problem.vehicle.has_restoring_forces
    nlp, x0, p = nlp_at_guess(problem, RefineOptions(intervals=12, solver="fatrop"))
    assert _names(nlp.dependent_goal_rows(x0, p)) == {"z", "qx", "qy", "w", "p", "q"}
    x = x0 + 1e-2 * np.random.default_rng(3).standard_normal(x0.shape)
    assert _names(nlp.dependent_goal_rows(x, p)) == {"p"}
