"""The refinement spec: validation naming the field, defaults, pickling."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from models.actuators import coordinate_inputs, torpedo_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.vehicle import ModelError, remus100_paper
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem


def _problem(**kwargs):
    vehicle = remus100_paper()
    actuators = kwargs.pop(
        "actuators", torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    )
    plant = Plant(
        vehicle,
        actuators,
        kwargs.pop("fluid", "viscous"),
        kwargs.pop("current_ned", (0.0, 0.0, 0.0)),
    )
    return RefinementProblem(
        kwargs.pop("plant", plant),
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
        ({"plant": remus100_paper()}, "plant"),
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


def test_an_invalid_current_is_refused_by_the_plant_naming_current_ned():
    with pytest.raises(ModelError) as info:
        _problem(current_ned=[0.0, np.nan, 0.0])
    assert info.value.field == "current_ned"


def test_the_ideal_fluid_refines_the_vehicle_without_drag():
    # the problem's vehicle, dynamics and NLP structure are the plant's model vehicle
    from ocp.options import RefineOptions
    from ocp.structure import structure_key, vehicle_fingerprint

    ideal = _problem(fluid="ideal")
    viscous = _problem()
    assert np.all(ideal.vehicle.drag == 0) and np.any(viscous.vehicle.drag != 0)
    np.testing.assert_array_equal(ideal.vehicle.metric, viscous.vehicle.metric)
    assert ideal.dynamics.vehicle is ideal.vehicle
    options = RefineOptions()
    assert structure_key(ideal, options) != structure_key(viscous, options)
    # the same drag-free vehicle stated explicitly in the viscous fluid: the same NLP
    plant = ideal.plant
    explicit = _problem(plant=Plant(ideal.vehicle, plant.actuators, "viscous"))
    assert structure_key(explicit, options) == structure_key(ideal, options)
    assert vehicle_fingerprint(explicit.vehicle) == vehicle_fingerprint(ideal.vehicle)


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
    np.testing.assert_array_equal(q.current_ned, [0.1, 0.0, 0.0])
    assert q.limits == p.limits
    ideal = pickle.loads(pickle.dumps(_problem(fluid="ideal")))
    assert ideal.plant.fluid == "ideal" and np.all(ideal.vehicle.drag == 0)
