"""An IPOPT solve that stops at its iteration limit is repeated from the same guess with
the monotone barrier update before the other MUMPS scaling, and the result says so."""

from __future__ import annotations

import numpy as np
import pytest

from models.actuators import torpedo_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.se3 import rotation_to_quaternion
from models.vehicle import remus100_paper
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, RefinementProblem

# the relative tolerance of IPOPT's optimum at tol 1e-6 (the two solves' paths differ)
OBJECTIVE_RTOL = 1e-4


def surge_rudder_turn() -> RefinementProblem:
    """Problem 3 of seed 1 of bench/bench_ocp_robustness.py: REMUS 100 (paper) on surge
    and rudder (20 N, 10 N), rest to rest from the origin heading north to 8.9 m south
    and 13.6 m west heading 14.8 deg, in 33.5 s, cold.  Measured: the adaptive barrier
    update solves it in 89 iterations, the monotone one in 64 (same objective)."""
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    level = rotation_to_quaternion(np.eye(3))
    # the goal to the last digit: the iteration counts of this non-convex problem move
    # with its rounding (a goal 1e-13 off took the monotone update 79 iterations)
    goal = rest_state(
        [-8.924351838185167, -13.573919648994925, 10.0],
        [0.9916242639285295, 0.0, 0.0, 0.1291561813782142],
    )
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], level),
        goal,
        Horizon.fixed(33.47596837412311),
    )


def test_a_solve_at_its_iteration_limit_is_solved_again_with_the_monotone_barrier() -> None:
    problem = surge_rudder_turn()
    alone = refine(problem, RefineOptions(verify=False, ipopt_fallback_mu_strategy=None))
    assert alone.status == "solved"
    assert 75 < alone.iterations <= 120  # measured 89: above the limit below
    options = RefineOptions(verify=False, max_iterations=75)
    result = refine(problem, options)
    assert result.status == "solved", result.notes
    assert result.solver_options["ipopt"]["mu_strategy"] == "monotone"  # the kept solve's
    assert result.solver_options["ipopt"]["mumps_scaling"] == 0  # 77 was not needed
    (note,) = [n for n in result.notes if n.startswith("IPOPT with the adaptive barrier")]
    assert "iteration_limit" in note and "kept the second: solved" in note
    assert not any("MUMPS scaling" in n for n in result.notes)
    assert result.objective == pytest.approx(alone.objective, rel=OBJECTIVE_RTOL)
    # without the fallbacks the limit is the answer
    limited = refine(
        problem,
        RefineOptions(
            verify=False,
            max_iterations=75,
            ipopt_fallback_mu_strategy=None,
            ipopt_fallback_scaling=None,
        ),
    )
    assert limited.status == "iteration_limit"


def test_the_barrier_update_is_checked() -> None:
    with pytest.raises(ValueError, match="ipopt_fallback_mu_strategy"):
        RefineOptions(ipopt_fallback_mu_strategy="probing")  # type: ignore[arg-type]
