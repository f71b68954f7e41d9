"""The result of a refinement: status, solver figures, trajectories and their check by
simulation.

Everything here is plain data (numbers, strings, arrays, frozen dataclasses), so a
result pickles back from a worker process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from models.trajectory import Trajectory, Verification
from ocp.verification import CollocationError
from tracking import TrackingController, TrackingVerification

Array = NDArray[np.float64]

RefinementStatus = Literal["solved", "infeasible", "iteration_limit", "time_limit", "failed"]

# How each solver's own return status maps to ours.  Anything not listed is "failed"
# (a numerical breakdown, an evaluation error), unless the constraint violation is
# below the tolerance, in which case an "acceptable" point is reported as solved.
_IPOPT_STATUS: dict[str, RefinementStatus] = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "solved",
    "Feasible_Point_Found": "solved",
    "Infeasible_Problem_Detected": "infeasible",
    "Restoration_Failed": "infeasible",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
}
_FATROP_STATUS: dict[str, RefinementStatus] = {
    # FATROP returns a number: 0 converged, 1 stopped (the iteration limit, or a
    # restoration phase that found no feasible point: told apart by the iteration
    # count, see classify_status); others are failures
    "0": "solved",
    "1": "iteration_limit",
}


def classify_status(
    solver: str,
    solver_status: str,
    max_violation: float,
    tolerance: float,
    *,
    iterations: int,
    max_iterations: int,
    elapsed_s: float,
    max_cpu_s: float,
) -> RefinementStatus:
    """Our status from the solver's return status and the final iterate.

    A solver that claims success but leaves constraints violated beyond ``tolerance``
    (scaled problems can do this) is reported as ``failed``; a solver that stops on
    an unlisted status but at the iteration or time limit is reported as such
    (FATROP's statuses are less specific than IPOPT's)."""
    table = _IPOPT_STATUS if solver == "ipopt" else _FATROP_STATUS
    status = table.get(solver_status)
    if solver == "fatrop" and status == "iteration_limit" and iterations < max_iterations:
        # FATROP's 1 before its iteration limit: the restoration phase gave up (its own
        # iterations are not counted); e.g. 50 m in 10 s with 2 N, which IPOPT calls
        # infeasible.  FATROP does not prove infeasibility, so this is a failure.
        status = "failed"
    if status is None:
        lowered = solver_status.lower()
        if "infeasib" in lowered:
            status = "infeasible"
        elif "iter" in lowered or iterations >= max_iterations:
            status = "iteration_limit"
        elif "time" in lowered or "cpu" in lowered or elapsed_s >= max_cpu_s:
            status = "time_limit"
        elif "success" in lowered or "acceptable" in lowered:
            status = "solved"
        else:
            status = "failed"
    if status == "solved" and not max_violation <= tolerance:
        status = "failed"
    return status


@dataclass(frozen=True)
class RefinementResult:
    """What a refinement produced.

    Attributes
    ----------
    status : {"solved", "infeasible", "iteration_limit", "time_limit", "failed"}
        Ours; ``failed`` is a numerical breakdown of the solver.
    solver_status : str
        The solver's own return status (e.g. IPOPT's ``Solve_Succeeded``).
    solver : str
        ``ipopt`` or ``fatrop``; ``solver_options`` the options that produced the result
        (solvers can end in different local optima of a hard problem).
    objective : float
        Value of the objective (see :class:`ocp.problem.Objective`).
    iterations : int
    build_time_s : float
        Time to build the NLP and its solver; 0 when the structure came from the cache
        (``cache_hit``).
    solve_time_s : float
        Wall time of the solver call, including setting parameters and initial guess.
    max_violation : float
        Largest violation of any constraint of the NLP at the returned point.
    horizon_s : float
    grid : Trajectory
        The N + 1 grid points; ``controls[k]`` is the control on interval k (the last
        row repeats the last interval's control).
    dense : Trajectory
        The collocation polynomials sampled every ``sample_dt_s``, the quaternion
        normalised, controls piecewise constant.
    verification : Verification or None
        Re-simulation of the piecewise-constant controls from the start state through
        the simulator; ``None`` if the solver returned no usable point.
    max_quaternion_norm_error : float
        ``max | |q| - 1 |`` over grid and collocation points.
    collocation_error : CollocationError or None
        The collocation's error over one interval, the largest
        (:func:`ocp.verification.collocation_error`); ``None`` without verification.
    warm_started : bool
    tracking : TrackingController or None
        The feedback along ``dense`` (the reference), when the options ask for it.
    tracking_verification : TrackingVerification or None
        The closed-loop flights of ``dense`` with ``tracking``.
    """

    status: RefinementStatus
    solver_status: str
    solver: str
    solver_options: dict[str, Any]
    objective: float
    iterations: int
    build_time_s: float
    solve_time_s: float
    cache_hit: bool
    max_violation: float
    horizon_s: float
    grid: Trajectory
    dense: Trajectory
    verification: Verification | None
    max_quaternion_norm_error: float
    warm_started: bool
    intervals: int
    degree: int
    scheme: str
    notes: tuple[str, ...] = field(default_factory=tuple)
    tracking: TrackingController | None = None
    tracking_verification: TrackingVerification | None = None
    collocation_error: CollocationError | None = None

    @property
    def success(self) -> bool:
        return self.status == "solved"

    @property
    def final_position_error_m(self) -> float:
        """Re-simulated final position against the goal (m); NaN without verification."""
        if self.verification is None:
            return float("nan")
        return self.verification.final_position_error_m

    @property
    def final_attitude_error_rad(self) -> float:
        if self.verification is None:
            return float("nan")
        return self.verification.final_attitude_error_rad

    @property
    def controls_on_intervals(self) -> Array:
        """``(N, m)`` piecewise-constant controls."""
        return self.grid.controls[:-1]
