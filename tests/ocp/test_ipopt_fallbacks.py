"""An IPOPT solve that stops at its iteration limit is repeated from the same guess with
the other barrier update before the other MUMPS scaling, and the result says so."""

from __future__ import annotations

import numpy as np
import pytest

from models.actuators import coordinate_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.se3 import rotation_to_quaternion
from models.vehicle import remus100_paper
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, PathLimits, RefinementProblem

# the relative tolerance of IPOPT's optimum at tol 1e-6 (the two solves' paths differ)
OBJECTIVE_RTOL = 1e-4


def banded_dive() -> RefinementProblem:
    """Problem 11 of seed 2 of bench/bench_ocp_robustness.py: REMUS 100 (paper), all six
    coordinate inputs (20 each), rest to rest from 10 m depth heading north to 18.0 m
    south, 4.4 m west and 0.54 m up, heading -65 deg, in 30.2 s, inside a depth band from
    7.46 m to 12 m, cold.  Measured: the monotone barrier update solves it in 64
    iterations, the adaptive one in 24, to the same objective."""
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, [1, 2, 3, 4, 5, 6], max_controls=[20.0] * 6)
    # the numbers to the last digit: the iteration counts of this non-convex problem
    # move with its rounding (a goal 1e-13 off another problem of the benchmark took
    # one update 79 iterations instead of 64)
    goal = rest_state(
        [-18.039464417476317, -4.4161886280471165, 9.458698794152138],
        [0.8416120327349774, 0.0, 0.0, -0.5400825736456413],
    )
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], rotation_to_quaternion(np.eye(3))),
        goal,
        Horizon.fixed(30.203563994444487),
        limits=PathLimits(depth_band_m=(7.458698794152138, 12.0)),
    )


def test_a_solve_at_its_iteration_limit_is_solved_again_with_the_other_barrier() -> None:
    problem = banded_dive()
    alone = refine(problem, RefineOptions(verify=False, ipopt_fallback_mu_strategy=None))
    assert alone.status == "solved"
    assert alone.solver_options["ipopt"]["mu_strategy"] == "monotone"  # the default
    assert 40 < alone.iterations <= 90  # measured 64: above the limit below
    result = refine(problem, RefineOptions(verify=False, max_iterations=40))
    assert result.status == "solved", result.notes
    assert result.solver_options["ipopt"]["mu_strategy"] == "adaptive"  # the kept solve's
    assert result.solver_options["ipopt"]["mumps_scaling"] == 0  # 77 was not needed
    (note,) = [n for n in result.notes if n.startswith("IPOPT with the monotone barrier")]
    assert "iteration_limit" in note and "kept the second: solved" in note
    assert not any("MUMPS scaling" in n for n in result.notes)
    assert result.objective == pytest.approx(alone.objective, rel=OBJECTIVE_RTOL)
    # without the fallbacks the limit is the answer
    limited = refine(
        problem,
        RefineOptions(
            verify=False,
            max_iterations=40,
            ipopt_fallback_mu_strategy=None,
            ipopt_fallback_scaling=None,
        ),
    )
    assert limited.status == "iteration_limit"


def test_the_barrier_update_is_checked() -> None:
    with pytest.raises(ValueError, match="ipopt_fallback_mu_strategy"):
        RefineOptions(ipopt_fallback_mu_strategy="probing")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ipopt_mu_strategy"):
        RefineOptions(ipopt_mu_strategy="quality")  # type: ignore[arg-type]
