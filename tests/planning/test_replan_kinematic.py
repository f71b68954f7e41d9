"""The re-plan of a reduced model from a moving start (``planning.replan.kinematic``).

- The stop is an exact motion of the forced dynamics: the full model simulated open
  loop (DOP853, rtol 1e-10) from the given state under the stop's controls ends at rest
  at the stop's end pose (measured 1e-9 m; asserted 1e-6 m, 1e-6 m/s) and passes through
  its samples.
- From 1 m/s of surge, the torpedo-surge-rudder set: ``planned``; the reference starts at
  the given state and ends at the goal; the nominal closed loop, flown from the given
  state, arrives.
- A start velocity outside the set's decoupled motions (pure sway, which neither T1 nor
  T5 produces alone) is ``unreachable`` with the residual.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.dynamics import simulate
from models.plant import Plant
from models.se3 import rotation_to_quaternion
from planning.planner import Limits
from planning.replan import replan_kinematic, stop_segment
from tests.planning.test_planner import pose, remus100_paper, torpedo_inputs

START = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.3)
SURGE = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def plant() -> Plant:
    v = remus100_paper()
    return Plant(v, torpedo_inputs(v, "torpedo-surge-rudder"), "viscous")


def _given_state(g: np.ndarray, xi: np.ndarray) -> np.ndarray:
    return np.r_[g[:3, 3], rotation_to_quaternion(g[:3, :3]), xi]


def test_the_stop_is_an_exact_motion_of_the_dynamics(plant: Plant) -> None:
    stop = stop_segment(plant, START, SURGE)
    assert not isinstance(stop, str), stop
    assert stop.duration_s >= 2.0
    assert stop.extent == pytest.approx(stop.duration_s / 3.0, rel=1e-12)  # |xi0| T / 3
    flight = simulate(plant.dynamics, _given_state(START, SURGE), stop.controls_at,
                      stop.samples.t_s)  # fmt: skip
    assert flight.success, flight.message
    end = flight.states[-1]
    assert np.max(np.abs(end[0:3] - stop.end_pose[:3, 3])) < 1e-6
    assert np.max(np.abs(end[7:13])) < 1e-6
    assert np.max(np.abs(flight.states[:, 0:3] - stop.samples.position)) < 1e-6


def test_a_moving_start_is_planned_and_flown_from_where_it_is(plant: Plant) -> None:
    goal = pose(20.0, 10.0, 10.0, 0.0, 0.0, np.pi)
    answer = replan_kinematic(plant, START, SURGE, goal, Limits(2.0, 0.5))
    assert answer.status == "planned", answer.reason
    assert answer.reference is not None and answer.tracking_verification is not None
    first = answer.reference.states[0]
    assert np.max(np.abs(first - _given_state(START, SURGE))) < 1e-12
    assert np.max(np.abs(answer.reference.position[-1] - goal[:3, 3])) < 1e-6
    assert answer.tracking_verification.flown, answer.tracking_verification.reason


def test_a_start_off_the_decoupled_motions_is_unreachable_with_its_residual(plant) -> None:
    sway = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    answer = replan_kinematic(plant, START, sway, pose(20.0, 0.0, 10.0, 0, 0, 0), Limits(2.0, 0.5))
    assert answer.status == "unreachable"
    assert "residual" in answer.reason and answer.plan is None
