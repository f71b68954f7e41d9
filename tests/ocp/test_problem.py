"""The refinement spec: validation naming the field, defaults, pickling."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from models.actuators import coordinate_inputs, torpedo_inputs
from models.dynamics import rest_state
from models.vehicle import remus100_paper
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem


def _problem(**kwargs):
    vehicle = remus100_paper()
    actuators = kwargs.pop(
        "actuators", torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    )
    return RefinementProblem(
        vehicle,
        actuators,
        kwargs.pop("start", rest_state([0, 0, 10], [1, 0, 0, 0])),
        kwargs.pop("goal", rest_state([10, 0, 10], [1, 0, 0, 0])),
        kwargs.pop("horizon", Horizon.fixed(20.0)),
        **kwargs,
    )


def test_defaults_rest_to_rest_energy_no_current():
    p = _problem()
    assert p.objective.kind == "energy"
    assert np.all(p.current_ned == 0)
    assert not p.has_rate_limits
    np.testing.assert_array_equal(p.control_scale, [20.0, 10.0])


def test_quaternion_is_normalised_and_arrays_frozen():
    p = _problem(goal=rest_state([10, 0, 10], [2.0, 0, 0, 0]))
    np.testing.assert_allclose(p.goal[3:7], [1, 0, 0, 0])
    with pytest.raises(ValueError):
        p.goal[0] = 1.0


def test_unbounded_inputs_have_unit_energy_scale():
    vehicle = remus100_paper()
    p = _problem(actuators=coordinate_inputs(vehicle, [1]))
    np.testing.assert_array_equal(p.control_scale, [1.0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"start": np.zeros(12)}, "start"),
        ({"goal": np.r_[np.zeros(3), np.zeros(4), np.zeros(6)]}, "goal.quaternion"),
        ({"current_ned": [0.0, np.nan, 0.0]}, "current_ned"),
        ({"limits": PathLimits(max_control_rates=(1.0,))}, "limits.max_control_rates"),
        (
            {"objective": Objective("time"), "horizon": Horizon.fixed(10.0)},
            "horizon_s",
        ),
    ],
)
def test_invalid_problems_name_the_field(kwargs, field):
    with pytest.raises(ProblemError) as info:
        _problem(**kwargs)
    assert info.value.field == field


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Horizon(0.0, 1.0), "horizon_s"),
        (lambda: Horizon(5.0, 1.0), "horizon_s"),
        (lambda: Horizon(1.0, 5.0, guess_s=9.0), "horizon_s"),
        (lambda: Objective("fastest"), "objective"),  # type: ignore[arg-type]
        (lambda: Objective("weighted", time_weight=-1.0), "objective.time_weight"),
        (lambda: PathLimits(depth_band_m=(5.0, 1.0)), "limits.depth_band_m"),
        (lambda: PathLimits(max_speed_mps=0.0), "limits.max_speed_mps"),
        (lambda: PathLimits(max_control_rates=(1.0, -1.0)), "limits.max_control_rates"),
    ],
)
def test_invalid_parts_name_the_field(build, field):
    with pytest.raises(ProblemError) as info:
        build()
    assert info.value.field == field


def test_horizon_guess_and_fixedness():
    assert Horizon.fixed(3.0).is_fixed
    free = Horizon(2.0, 6.0)
    assert not free.is_fixed and free.initial_s == 4.0
    assert Horizon(2.0, 6.0, guess_s=5.0).initial_s == 5.0


def test_problem_pickles():
    p = _problem(current_ned=[0.1, 0.0, 0.0], limits=PathLimits(depth_band_m=(5.0, 20.0)))
    q = pickle.loads(pickle.dumps(p))
    np.testing.assert_array_equal(q.goal, p.goal)
    np.testing.assert_array_equal(q.actuators.fields, p.actuators.fields)
    assert q.limits == p.limits
