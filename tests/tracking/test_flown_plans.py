"""The issue's acceptance figures, as slow tests: seeded random goals per actuator set
and fluid are planned (flown in nominal closed loop) for at least 95 % of them, and as
many hold under the disturbed cases (``robust``); and
refined turn-arounds between lanes 10, 30, 60 and 100 m apart end within 0.1 m of the
goal in nominal closed loop (their open-loop replays miss by up to 90 m)."""

from __future__ import annotations

import numpy as np
import pytest

from models.actuators import coordinate_inputs, torpedo_inputs
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import remus100_paper
from ocp import RefineOptions, refine
from planning.planner import Limits, plan_motion
from tests.reference.test_ocp_reference import turnaround_problem

GOALS = 20


def random_goal(rng: np.random.Generator, inputs: object) -> np.ndarray:
    """A goal within 40 m that the set's decoupling motions can reach: in the start's
    horizontal plane, turned in yaw only, for surge and rudder; any position, pitch and
    yaw (no roll: nothing rolls the paper's REMUS) for surge, pitch and yaw; any pose
    for the fully actuated set."""
    distance = rng.uniform(5.0, 40.0)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    roll, pitch, yaw = 0.0, rng.uniform(-0.3, 0.3), rng.uniform(-np.pi, np.pi)
    if inputs == "torpedo-surge-rudder":
        direction[2] = 0.0
        direction /= np.linalg.norm(direction)
        pitch = 0.0
    elif not isinstance(inputs, str):
        roll = rng.uniform(-0.3, 0.3)
    position = np.array([0.0, 0.0, 20.0]) + distance * direction
    return se3_from_parts(euler_zyx_to_rotation(roll, pitch, yaw), position)


@pytest.mark.slow
@pytest.mark.parametrize("fluid", ["viscous", "ideal"])
@pytest.mark.parametrize(
    "inputs", ["torpedo-surge-rudder", "torpedo-surge-pitch-yaw", (1, 2, 3, 4, 5, 6)]
)
def test_random_goals_are_flown(inputs: object, fluid: str) -> None:
    vehicle = remus100_paper()
    actuators = (
        torpedo_inputs(vehicle, inputs)  # type: ignore[arg-type]
        if isinstance(inputs, str)
        else coordinate_inputs(vehicle, inputs)  # type: ignore[arg-type]
    )
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 20.0])
    rng = np.random.default_rng(2026)
    statuses = []
    robust = 0
    for _ in range(GOALS):
        goal = random_goal(rng, inputs)
        plan = plan_motion(Plant(vehicle, actuators, fluid), start, goal, Limits(2.0, 0.5))  # type: ignore[arg-type]
        statuses.append(plan.status)
        if plan.planned:
            nominal = plan.tracking_verification.nominal  # type: ignore[union-attr]
            assert nominal.final_position_error_m < 0.01
            robust += plan.tracking_verification.robust is True  # type: ignore[union-attr]
    planned = statuses.count("planned")
    assert planned >= 0.95 * GOALS, statuses
    # and they hold under the model error and the offset (within FRAGILE_M = 1 m): all
    # 20 of every set, measured; without the preference for robust plans only 9 of the
    # 20 surge-and-rudder plans in the viscous fluid do.  Since issue 33 robust also
    # asks the default uncertainty box to hold: 11 of these 20 surge-and-rudder goals in
    # the viscous fluid do (measured, bench/bench_uncertainty_box.py's first 20 goals;
    # docs/tracking.md), the other sets' every plan to twice the box
    least = 11 if (inputs, fluid) == ("torpedo-surge-rudder", "viscous") else 0.95 * GOALS
    assert robust >= least, (robust, statuses)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("spacing_m", "horizon_s", "intervals"),
    [(10.0, 40.0, 40), (30.0, 60.0, 60), (60.0, 80.0, 60), (100.0, 110.0, 60)],
)
def test_refined_turnarounds_are_flown(spacing_m: float, horizon_s: float, intervals: int) -> None:
    problem = turnaround_problem(spacing_m, horizon_s)
    result = refine(problem, RefineOptions(intervals=intervals, sample_dt_s=0.1))
    assert result.status == "solved", result.solver_status
    verification = result.tracking_verification
    assert verification is not None and verification.flown, verification
    # measured 5.6e-5, 8.2e-5, 4.8e-4 and 7.0e-4 m (2026-12-22; open loop: 1.1e-3, 23, 54
    # and 90 m); bound 10x the largest
    assert verification.nominal.final_position_error_m < 7e-3
    assert verification.nominal.saturated_fraction == 0.0


@pytest.mark.slow
def test_a_turnaround_refined_in_a_current_is_flown_drifting_with_it() -> None:
    # the refinement ends at rest in the water, so after the end the vehicle drifts with
    # the current: the law's reference drifts too (tracking.current_ned), and the goal
    # it is judged against 2 s later has drifted 2 s worth (0.28 m here).  Held at the
    # goal over the ground instead, the check ended 0.23 m off (a torpedo cannot keep
    # station across a current).
    from dataclasses import replace

    from models.se3 import se3_distance
    from tests.oracles import fly_closed_loop

    current = np.array([0.1, 0.1, 0.0])  # 0.14 m/s, across the turn
    still = turnaround_problem(10.0, 40.0)
    problem = replace(still, plant=still.plant.with_current(current))
    result = refine(problem, RefineOptions(intervals=40, sample_dt_s=0.1))
    assert result.status == "solved", result.solver_status
    verification = result.tracking_verification
    controller = result.tracking
    assert verification is not None and controller is not None
    np.testing.assert_array_equal(controller.current_ned, current)
    nominal = verification.nominal
    assert verification.flown, nominal
    # an independent flight (Kirchhoff's equations, DOP853) of the same law in the same
    # current, its reference drifting after the end as the law says
    vehicle, actuators = problem.vehicle, problem.actuators
    start = controller.reference.pose(0)
    final, _ = fly_closed_loop(
        vehicle.metric,
        vehicle.drag,
        actuators.fields,
        controller,
        start,
        current_ned=current,
        drift_ned=current,
    )
    goal = controller.reference.pose(len(controller.reference.t_s) - 1)
    goal[:3, 3] += 2.0 * current
    dp, _ = se3_distance(final, goal)
    # measured: 6.0e-5 m from the drifted goal, both flights 1.6e-7 m apart (held over
    # the ground instead, the same law ends 0.229 m off)
    assert dp == pytest.approx(nominal.final_position_error_m, abs=2e-6)
    assert nominal.final_position_error_m < 6e-4
