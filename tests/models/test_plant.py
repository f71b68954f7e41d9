"""The plant bundle: its dynamics are the vehicle's (no drag in the ideal fluid), it
validates its fields, and it pickles for worker processes."""

import pickle

import numpy as np
import pytest

from models.actuators import coordinate_inputs
from models.dynamics import DynamicsModel
from models.plant import Plant
from models.vehicle import ModelError, remus100_paper


def _plant(fluid: str = "viscous") -> Plant:
    vehicle = remus100_paper()
    return Plant(vehicle, coordinate_inputs(vehicle, (1, 2, 3, 4, 5, 6)), fluid, (0.1, 0, 0))  # type: ignore[arg-type]


def test_viscous_plant_evaluates_the_vehicle_dynamics() -> None:
    plant = _plant()
    x = np.array([1, 2, 3, 1, 0, 0, 0, 1.0, 0.2, -0.1, 0.05, 0.1, -0.2])
    sigma = np.arange(6.0)
    direct = DynamicsModel(plant.vehicle, plant.actuators).state_derivative(x, sigma, (0.1, 0, 0))
    np.testing.assert_array_equal(
        plant.dynamics.state_derivative(x, sigma, plant.current_ned), direct
    )


def test_ideal_plant_has_no_drag() -> None:
    plant = _plant("ideal")
    np.testing.assert_array_equal(plant.model_vehicle.drag, np.zeros(6))
    assert np.any(plant.vehicle.drag > 0)
    # pure surge, no control: without drag the surge speed does not change
    x = np.array([0, 0, 0, 1, 0, 0, 0, 1.5, 0, 0, 0, 0, 0.0])
    assert plant.dynamics.state_derivative(x, np.zeros(6))[7] == 0.0
    assert _plant().dynamics.state_derivative(x, np.zeros(6))[7] < 0.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"fluid": "water"}, "fluid"),
        ({"current_ned": (0, 0)}, "current_ned"),
        ({"current_ned": (np.nan, 0, 0)}, "current_ned"),
    ],
)
def test_plant_rejects_bad_fields(kwargs: dict, field: str) -> None:
    vehicle = remus100_paper()
    with pytest.raises(ModelError) as info:
        Plant(vehicle, coordinate_inputs(vehicle, (1,)), **kwargs)
    assert info.value.field == field


def test_plant_pickles_without_its_casadi_cache() -> None:
    plant = _plant()
    _ = plant.dynamics  # fill the cache
    copy = pickle.loads(pickle.dumps(plant))
    x = np.array([0, 0, 0, 1, 0, 0, 0, 1.0, 0, 0, 0, 0.1, 0.0])
    np.testing.assert_array_equal(
        copy.dynamics.state_derivative(x, np.ones(6)),
        plant.dynamics.state_derivative(x, np.ones(6)),
    )
