"""Checks of a refined point: the open-loop re-simulation of its controls on the
full dynamics, and the collocated quaternions' norm error."""

from __future__ import annotations

import numpy as np

from models.dynamics import STATE_SIZE, simulate_piecewise_polynomial, state_pose
from models.trajectory import Verification, compare_with_plan
from ocp.guess import InitialGuess
from ocp.problem import RefinementProblem

NX = STATE_SIZE


def resimulate(problem: RefinementProblem, point: InitialGuess) -> Verification:
    """Re-simulate the refined controls (constant on each interval) on the full dynamics
    (``problem.plant.dynamics``, in the plant's current) from the problem's start, by
    CVODES at rtol 1e-12; the deviation is measured against the refined states at the
    grid points."""
    model = problem.dynamics
    N = len(point.controls)
    breakpoints = point.horizon_s * np.arange(N + 1) / N
    # Start exactly at the problem's start: the collocated first state equals it only to
    # rounding, and a torpedo in surge is open-loop unstable (Munk moment), so even
    # 1e-15 off the symmetry plane would grow into a visible out-of-plane drift.
    sim = simulate_piecewise_polynomial(
        model,
        problem.start,
        breakpoints,
        [np.asarray(u, dtype=float).reshape(-1, 1) for u in point.controls],
        current_ned=problem.current_ned,
        rtol=1e-12,
        atol=1e-12,
        points_per_segment=1,
    )
    planned = np.asarray(point.states[:, 0:3], dtype=float).copy()
    planned[0] = problem.start[0:3]
    return compare_with_plan(sim, planned, state_pose(problem.goal))


def quaternion_norm_error(point: InitialGuess) -> float:
    q = np.vstack([point.states[:, 3:7], point.collocation_states.reshape(-1, NX)[:, 3:7]])
    return float(np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)))


__all__ = ["quaternion_norm_error", "resimulate"]
