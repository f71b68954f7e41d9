"""Checks of a refined point: the open-loop re-simulation of its controls on the
full dynamics, the collocation's own error over each interval, and the collocated
quaternions' norm error."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.dynamics import (
    STATE_SIZE,
    IntegrationOptions,
    simulate_piecewise_polynomial,
    state_pose,
)
from models.se3 import se3_distance
from models.trajectory import Verification, compare_with_plan
from ocp.guess import InitialGuess
from ocp.problem import RefinementProblem

NX = STATE_SIZE
# CVODES at rtol 1e-12, the state at each interval's end only
SEGMENT_ENDS = IntegrationOptions(rtol=1e-12, atol=1e-12, points_per_segment=1)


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
        options=SEGMENT_ENDS,
    )
    planned = np.asarray(point.states[:, 0:3], dtype=float).copy()
    planned[0] = problem.start[0:3]
    return compare_with_plan(sim, planned, state_pose(problem.goal))


@dataclass(frozen=True)
class CollocationError:
    """The collocation's local error: over each interval, the full dynamics integrated
    from the collocated state at its start with its (constant) controls, against the
    collocated state at its end.  ``position_m`` (m) and ``attitude_rad`` (rad) are the
    largest over the intervals, ``interval`` (0-based) and ``at_s`` (its start, s) where
    the position error is largest.

    Unlike the open-loop re-simulation from the start, nothing compounds here: an
    interval starts on the collocated state.  So this measures how well the grid
    resolves the motion, whatever the motion's stability; the tracking feedback holds
    the collocation polynomials and has to absorb what they are off the dynamics.  The
    schema's refinement has 3.5e-6 m at its 40 intervals and 1.5 cm at 8 (whose closed
    loop still arrives within 1.8 mm); a fuzzed one of 26 intervals over 29 s that
    swung the paper's REMUS in roll at up to 5 rad/s had 0.45 m (0.15 m at 52
    intervals), and its closed loop missed the goal by 4.7 cm."""

    position_m: float
    attitude_rad: float
    interval: int
    at_s: float


def collocation_error(problem: RefinementProblem, point: InitialGuess) -> CollocationError:
    """:class:`CollocationError` of ``point`` (CVODES at rtol 1e-12, in the plant's
    current); NaN where an interval's integration fails."""
    N = len(point.controls)
    h = point.horizon_s / N
    position = np.full(N, np.nan)
    attitude = np.full(N, np.nan)
    # the grid states as the result gives them, quaternions normalised (the collocated
    # ones are unit only to the collocation's error, max_quaternion_norm_error)
    states = np.asarray(point.states, dtype=float).copy()
    states[:, 3:7] /= np.linalg.norm(states[:, 3:7], axis=1, keepdims=True)
    for k in range(N):
        sim = simulate_piecewise_polynomial(
            problem.dynamics,
            states[k],
            [0.0, h],
            [np.asarray(point.controls[k], dtype=float).reshape(-1, 1)],
            current_ned=problem.current_ned,
            options=SEGMENT_ENDS,
        )
        if sim.success and np.all(np.isfinite(sim.states)):
            end = state_pose(states[k + 1])
            position[k], attitude[k] = se3_distance(state_pose(sim.states[-1]), end)
    if np.all(np.isnan(position)):
        return CollocationError(float("nan"), float("nan"), 0, 0.0)
    worst = int(np.nanargmax(position))
    return CollocationError(
        float(np.nanmax(position)), float(np.nanmax(attitude)), worst, worst * h
    )


def quaternion_norm_error(point: InitialGuess) -> float:
    q = np.vstack([point.states[:, 3:7], point.collocation_states.reshape(-1, NX)[:, 3:7]])
    return float(np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)))


__all__ = ["CollocationError", "collocation_error", "quaternion_norm_error", "resimulate"]
