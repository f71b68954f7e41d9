"""``ocp.solution.classify_status``: every path from a solver's return status and final
iterate to ours, including the ones no real solve in the suite reaches (unlisted
statuses, a claimed success that leaves the constraints violated)."""

from __future__ import annotations

import pytest

from ocp.solution import classify_status

TOL = 1e-6


def status(
    solver: str,
    solver_status: str,
    violation: float = 0.0,
    *,
    iterations: int = 10,
    max_iterations: int = 500,
    elapsed_s: float = 1.0,
    max_cpu_s: float = 30.0,
) -> str:
    return classify_status(
        solver,
        solver_status,
        violation,
        TOL,
        iterations=iterations,
        max_iterations=max_iterations,
        elapsed_s=elapsed_s,
        max_cpu_s=max_cpu_s,
    )


@pytest.mark.parametrize(
    ("solver_status", "expected"),
    [
        ("Solve_Succeeded", "solved"),
        ("Solved_To_Acceptable_Level", "solved"),
        ("Feasible_Point_Found", "solved"),
        ("Infeasible_Problem_Detected", "infeasible"),
        ("Restoration_Failed", "infeasible"),
        ("Maximum_Iterations_Exceeded", "iteration_limit"),
        ("Maximum_CpuTime_Exceeded", "time_limit"),
        ("Maximum_WallTime_Exceeded", "time_limit"),
    ],
)
def test_ipopt_table(solver_status: str, expected: str) -> None:
    assert status("ipopt", solver_status) == expected


def test_fatrop_numbers() -> None:
    assert status("fatrop", "0") == "solved"
    assert status("fatrop", "1", iterations=500) == "iteration_limit"
    # 1 before the iteration limit: the restoration phase gave up, which proves nothing
    assert status("fatrop", "1", iterations=37) == "failed"


@pytest.mark.parametrize(
    ("solver_status", "expected"),
    [
        ("Locally_Infeasible", "infeasible"),
        ("too_many_iterations", "iteration_limit"),
        ("Time_Out", "time_limit"),
        ("CPU budget spent", "time_limit"),
        ("SUCCESS", "solved"),
        ("acceptable point", "solved"),
        ("Error_In_Step_Computation", "failed"),
        ("-3", "failed"),
    ],
)
def test_unlisted_statuses_by_their_words(solver_status: str, expected: str) -> None:
    assert status("ipopt", solver_status) == expected


def test_unlisted_statuses_by_the_limits_reached() -> None:
    # no word to go by: the iterate's own counters decide
    assert status("fatrop", "-1", iterations=500, max_iterations=500) == "iteration_limit"
    assert status("fatrop", "-1", elapsed_s=30.0, max_cpu_s=30.0) == "time_limit"
    assert status("fatrop", "-1") == "failed"


@pytest.mark.parametrize(
    ("solver", "solver_status"),
    [("ipopt", "Solve_Succeeded"), ("ipopt", "Solved_To_Acceptable_Level"), ("fatrop", "0")],
)
def test_a_success_that_violates_the_constraints_is_a_failure(
    solver: str, solver_status: str
) -> None:
    assert status(solver, solver_status, violation=TOL) == "solved"  # at the tolerance
    assert status(solver, solver_status, violation=10 * TOL) == "failed"
    assert status(solver, solver_status, violation=float("nan")) == "failed"
    # only a success is re-judged: a limit stays the limit it was
    assert status("ipopt", "Maximum_Iterations_Exceeded", violation=1.0) == "iteration_limit"
