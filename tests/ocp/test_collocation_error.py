"""``ocp.verification.collocation_error``: the collocation's own error over one interval,
against an independent integrator (scipy's DOP853 through ``models.dynamics.simulate``),
and the note a refinement whose closed loop misses gets from it."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from models.dynamics import simulate, state_pose
from models.se3 import se3_distance
from ocp.driver import refine
from service.schemas.refinements import RefineRequest
from service.usecases.refinement import refinement_problem
from service.usecases.refinement import run as run_refine


def example(intervals: int) -> RefineRequest:
    body: dict[str, Any] = copy.deepcopy(
        RefineRequest.model_config["json_schema_extra"]["examples"][0]
    )
    body["refine"].update(intervals=intervals)
    return RefineRequest.model_validate(body)


def test_the_interval_error_is_what_an_independent_integrator_measures() -> None:
    # the schema's refinement (surge and rudder, 10 m to the side and turned about)
    # at 8 intervals over 40 s: coarse, 1.5 cm off over one interval when measured
    problem, options, warm, _ = refinement_problem(example(8))
    result = refine(problem, options, warm_start=warm)
    assert result.status == "solved", result.notes
    states = result.grid.states
    controls = result.controls_on_intervals
    h = result.horizon_s / result.intervals
    expected = []
    for k in range(result.intervals):
        u = controls[k]
        sim = simulate(
            problem.dynamics, states[k], lambda t, u=u: u, [0.0, h], rtol=1e-12, atol=1e-12
        )
        expected.append(se3_distance(state_pose(sim.states[-1]), state_pose(states[k + 1])))
    position = np.array([e[0] for e in expected])
    attitude = np.array([e[1] for e in expected])
    found = result.collocation_error
    assert found is not None
    # CVODES and DOP853 at rtol 1e-12 against a centimetre: 1e-6 relative is 1e-8 m
    assert found.position_m == pytest.approx(position.max(), rel=1e-6)
    assert found.attitude_rad == pytest.approx(attitude.max(), rel=1e-6)
    assert found.interval == int(np.argmax(position))
    assert found.at_s == pytest.approx(found.interval * h)
    assert 1e-3 < found.position_m < 0.1  # coarse, measured 1.5e-2 m


def test_a_finer_grid_resolves_the_motion() -> None:
    coarse = run_refine(example(8))
    fine = run_refine(example(40))
    assert coarse.collocation_error is not None and fine.collocation_error is not None
    coarse_m, fine_m = coarse.collocation_error.position_m, fine.collocation_error.position_m
    assert coarse_m is not None and fine_m is not None
    assert fine_m < 1e-4 < 1e-3 < coarse_m  # measured 3.5e-6 m and 1.5e-2 m
    # both fly (the feedback absorbs 1.5 cm an interval here): no note either way
    for out in (coarse, fine):
        assert out.verification is not None and out.verification.closed_loop is not None
        assert out.verification.closed_loop.flown
        assert not any(n.startswith("the collocation's own error") for n in out.notes)


def test_a_closed_loop_that_misses_is_explained_by_a_coarse_grid() -> None:
    # 4 intervals over 40 s: the solve stops at its iteration limit on a trajectory
    # 2.4 m off the dynamics over one interval (measured); the closed loop misses, and
    # the notes say why
    out = run_refine(example(4))
    assert out.verification is not None and out.verification.closed_loop is not None
    assert not out.verification.closed_loop.flown
    assert out.collocation_error is not None and out.collocation_error.position_m > 0.1
    note = next(n for n in out.notes if n.startswith("the collocation's own error"))
    assert "more intervals" in note and "of 4" in note
