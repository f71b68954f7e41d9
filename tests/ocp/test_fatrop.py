"""FATROP on the collocation NLP: it converges to IPOPT's optimum once the goal
conditions no input can move are not handed to it as equations (docs/ocp.md, FATROP).
No timed assertions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from models.actuators import coordinate_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.vehicle import remus100_paper, remus100_righting
from ocp.cache import cached_nlp
from ocp.driver import refine
from ocp.guess import initial_guess
from ocp.nlp import GOAL_ROW_NAMES
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, RefinementProblem
from tests.ocp.test_collocation import LEVEL, M1, surge
from tests.reference.test_ocp_reference import depth_problem, turnaround_problem

OBJECTIVE_RTOL = 2e-6  # FATROP's optimum against IPOPT's (measured 0 to 1.8e-7: 10x)


def turnaround() -> RefinementProblem:
    """The reference turn-around: lanes 10 m apart, 40 s."""
    return turnaround_problem(10.0, 40.0)


def depth_change() -> RefinementProblem:
    """The reference depth change (C_G below C_B) inside a depth band of 9 to 15 m."""
    return replace(depth_problem(remus100_righting()), limits=PathLimits(depth_band_m=(9.0, 15.0)))


def _names(rows) -> set[str]:
    return {GOAL_ROW_NAMES[i] for i in rows}


def fully_actuated(problem: RefinementProblem) -> RefinementProblem:
    """The same problem with all six coordinate inputs (20 N or N m each)."""
    six = coordinate_inputs(problem.vehicle, [1, 2, 3, 4, 5, 6], max_controls=[20.0] * 6)
    return replace(problem, plant=problem.plant.with_actuators(six))


def time_optimal_surge() -> RefinementProblem:
    """20 m rest to rest, bounded 10 N, no drag, horizon free in [5, 60] s."""
    return surge(
        20.0, Horizon(5.0, 60.0, guess_s=30.0), bound=10.0, drag=0.0, objective=Objective("time")
    )


def nlp_at_guess(problem: RefinementProblem, options: RefineOptions):
    """The cached NLP with the problem's values set: (nlp, initial point, parameters)."""
    nlp, _ = cached_nlp(problem, options)
    nlp._objective_scale = 1.0
    p = nlp.set_problem(problem)
    return nlp, nlp.pack(initial_guess(problem, options)), p


def _dependent(problem: RefinementProblem, intervals: int) -> set[str]:
    nlp, x0, p = nlp_at_guess(problem, RefineOptions(intervals=intervals, solver="fatrop"))
    return _names(nlp.dependent_goal_rows(x0, p))


def test_goal_conditions_no_input_moves_are_found():
    """The rows that made FATROP's equality Jacobian rank deficient: a pure surge
    moves only x and u; a planar turn (surge and rudder) leaves depth, roll, pitch and
    their rates; a depth change with pitch and yaw torques leaves only roll."""
    assert _dependent(surge(bound=50.0), 12) == set(GOAL_ROW_NAMES) - {"x", "u"}
    assert _dependent(turnaround(), 12) == {"z", "qx", "qy", "w", "p", "q"}
    assert _dependent(depth_change(), 12) == {"qx", "p"}
    # fully actuated: every goal condition is reachable, nothing is dependent
    assert _dependent(fully_actuated(turnaround()), 12) == set()


@pytest.mark.parametrize(
    "name, problem, intervals",
    [
        ("surge with drag", surge(20.0), 20),
        ("turn-around", turnaround(), 20),
        ("depth change in a band", depth_change(), 20),
        ("rate-bounded surge", surge(limits=PathLimits(max_control_rates=(2.0,))), 20),
        ("time-optimal surge (free horizon)", time_optimal_surge(), 20),
    ],
)
def test_fatrop_solves_and_agrees_with_ipopt(name, problem, intervals):
    ipopt = refine(problem, RefineOptions(intervals=intervals, verify=False))
    fatrop = refine(
        problem,
        RefineOptions(intervals=intervals, solver="fatrop", max_iterations=300, verify=False),
    )
    assert ipopt.status == "solved", name
    assert fatrop.status == "solved", (name, fatrop.solver_status, fatrop.iterations)
    assert fatrop.solver_status == "0"
    assert fatrop.objective == pytest.approx(ipopt.objective, rel=OBJECTIVE_RTOL)
    assert fatrop.horizon_s == pytest.approx(ipopt.horizon_s, rel=OBJECTIVE_RTOL)
    # every goal condition holds, the ones FATROP saw unbounded included
    assert fatrop.max_violation < 1e-6
    np.testing.assert_allclose(fatrop.grid.position[-1], problem.goal[0:3], atol=1e-6)
    np.testing.assert_allclose(fatrop.grid.velocity[-1], problem.goal[7:13], atol=1e-6)
    assert any(note.startswith("FATROP: the goal conditions") for note in fatrop.notes)
    assert any(note.startswith("max_cpu_s (30 s) does not bound") for note in fatrop.notes)
    assert not any(note.startswith("max_cpu_s") for note in ipopt.notes)


def test_depth_band_at_the_default_intervals_ipopt_and_fatrop_agree():
    """The depth change in its band (the goal on the band's edge) at N = 50, the
    library's default.  With MUMPS's automatic scaling (IPOPT's default, 77) IPOPT ran
    into its iteration limit here (500 iterations, 12 s; at N = 100 each iteration took
    0.7 s); with none (``ipopt_mumps_scaling = 0``, ours) it solves.  FATROP, with its
    own linear algebra, reaches the same optimum (measured 2e-7 apart)."""
    problem = depth_change()
    ipopt = refine(problem, RefineOptions(intervals=50, verify=False))
    fatrop = refine(
        problem,
        RefineOptions(intervals=50, solver="fatrop", max_iterations=300, verify=False),
    )
    assert ipopt.status == "solved", (ipopt.solver_status, ipopt.iterations)
    assert not any(n.startswith("IPOPT with MUMPS") for n in ipopt.notes)  # scaling 0 alone
    assert fatrop.status == "solved", (fatrop.solver_status, fatrop.iterations)
    assert ipopt.objective == pytest.approx(fatrop.objective, rel=OBJECTIVE_RTOL)
    for result in (ipopt, fatrop):  # the band holds to the violation tolerance
        assert result.grid.position[:, 2].min() >= 9.0 - 1e-6
        assert result.grid.position[:, 2].max() <= 15.0 + 1e-6


def test_an_ipopt_solve_that_stalls_is_repeated_with_the_other_scaling():
    """The depth change in its band with MUMPS's automatic scaling first, which crawls
    there (24 ms an iteration at N = 50, against 13 ms without scaling): at 60
    iterations it stops at its limit, the fallback without scaling solves, and the
    result is that solve's, with a note saying both."""
    problem = depth_change()
    options = RefineOptions(
        intervals=50,
        verify=False,
        max_iterations=60,
        ipopt_mumps_scaling=77,
        ipopt_fallback_scaling=0,
        ipopt_fallback_mu_strategy=None,  # the scaling's fallback alone
    )
    result = refine(problem, options)
    assert result.status == "solved", result.notes
    assert result.solver_options["ipopt"]["mumps_scaling"] == 0  # the kept solve's
    (note,) = [n for n in result.notes if n.startswith("IPOPT with MUMPS scaling 77 ended")]
    assert "iteration_limit" in note and "kept the second: solved" in note
    alone = refine(problem, RefineOptions(intervals=50, verify=False, ipopt_fallback_scaling=None))
    assert alone.status == "solved"
    assert result.objective == pytest.approx(alone.objective, rel=OBJECTIVE_RTOL)
    assert not any(n.startswith("IPOPT with MUMPS") for n in alone.notes)


def test_time_optimum_of_fatrop_is_the_closed_form():
    L, F = 20.0, 10.0
    problem = surge(
        L, Horizon(5.0, 60.0, guess_s=30.0), bound=F, drag=0.0, objective=Objective("time")
    )
    result = refine(problem, RefineOptions(intervals=20, solver="fatrop", verify=False))
    assert result.status == "solved"
    assert result.horizon_s == pytest.approx(2 * np.sqrt(L * M1 / F), rel=1e-4)


def test_fatrop_warm_start_and_cached_solver():
    problem = turnaround()
    options = RefineOptions(intervals=20, solver="fatrop", max_iterations=300)
    cold = refine(problem, options)
    warm = refine(problem, options, warm_start=cold.dense)
    assert cold.status == warm.status == "solved"
    assert warm.cache_hit and warm.build_time_s == 0.0
    assert warm.iterations < cold.iterations
    assert warm.objective == pytest.approx(cold.objective, rel=1e-14)  # measured 1.2e-15
    assert cold.final_position_error_m < 0.1  # the re-simulation: measured 1.2e-2 m


def test_without_freeing_the_dependent_goals_fatrop_sees_all_of_them():
    """The switch: every goal condition an equation again (FATROP then stalls on the
    turn-around, at its iteration limit; and it says nothing about freed rows)."""
    options = RefineOptions(
        intervals=12, solver="fatrop", max_iterations=5, fatrop_free_dependent_goals=False
    )
    result = refine(turnaround(), options)
    # it stalls: FATROP returns 1 at its iteration limit
    assert result.status == "iteration_limit" and result.solver_status == "1"
    assert result.iterations >= options.max_iterations
    assert not any(note.startswith("FATROP") for note in result.notes)


def test_fatrop_on_an_infeasible_problem_is_a_failure_not_an_iteration_limit():
    """50 m in 10 s with 2 N (IPOPT: ``infeasible``): FATROP's restoration phase gives up
    and it returns 1 well before its iteration limit; that is reported as ``failed``
    (FATROP does not prove infeasibility), the goal violation as it is."""
    vehicle = remus100_paper()
    problem = RefinementProblem(
        Plant(vehicle, coordinate_inputs(vehicle, [1], max_controls=[2.0])),
        rest_state([0, 0, 10], LEVEL),
        rest_state([50, 0, 10], LEVEL),
        Horizon.fixed(10.0),
    )
    options = RefineOptions(intervals=20, solver="fatrop", max_iterations=300, verify=False)
    result = refine(problem, options)
    assert result.solver_status == "1"
    assert result.iterations < options.max_iterations
    assert result.status == "failed"
    assert result.max_violation > 1.0


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_replan_from_a_nearby_optimum_with_a_small_barrier_start(solver):
    """The re-plan of ``bench/bench_ocp.py``: the turn-around's optimum warm-starts the
    same turn with the goal 0.5 m further; started at ``mu_init`` 1e-3 instead of the
    default 0.1 the solver reaches the same optimum."""
    problem = turnaround()
    moved = replace(problem, goal=problem.goal + np.r_[0.5, np.zeros(12)])
    options = RefineOptions(intervals=20, solver=solver, max_iterations=300, verify=False)
    cold = refine(problem, options)
    assert cold.status == "solved"
    default = refine(moved, options, warm_start=cold.dense)
    small = refine(moved, replace(options, mu_init=1e-3), warm_start=cold.dense)
    assert default.status == small.status == "solved"
    assert small.objective == pytest.approx(default.objective, rel=1e-6)
    assert small.solver_options[solver]["mu_init"] == 1e-3
