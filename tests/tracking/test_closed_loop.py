"""The closed loop: it returns to the reference after an initial offset, the CVODES
flight agrees with an independent Kirchhoff/DOP853 flight of the numpy law, and the
verification's figures are what the states say."""

from __future__ import annotations

import numpy as np
import pytest

from models.actuators import coordinate_inputs, torpedo_inputs
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_distance, se3_from_parts
from models.vehicle import remus100_paper
from planning.planner import Limits, PlanOptions, plan_motion
from tests.oracles import fly_closed_loop
from tracking import (
    TrackingOptions,
    VerificationOptions,
    design_tracking,
    error_state,
    verify_tracking,
)
from tracking.closed_loop import simulate_closed_loop
from tracking.errors import state_from_error
from tracking.uncertainty import UncertaintyBox

START = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])


def _pose(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    return se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.deg2rad(yaw_deg)), [x, y, z])


@pytest.fixture(scope="module")
def torpedo_plan():  # type: ignore[no-untyped-def]
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    plant = Plant(vehicle, actuators, "viscous")
    plan = plan_motion(plant, START, _pose(20, 10, 10, 180), Limits(2, 0.5))
    assert plan.planned, plan.reason
    return plant, plan


def test_the_closed_loop_returns_to_the_reference_after_an_offset(torpedo_plan) -> None:  # type: ignore[no-untyped-def]
    plant, plan = torpedo_plan
    controller = plan.tracking
    ref = controller.reference
    offset = np.zeros(12)
    offset[1], offset[5] = 1.0, np.deg2rad(10.0)  # 1 m sideways, 10 deg of yaw
    run = simulate_closed_loop(plant.dynamics, controller, state_from_error(ref.states[0], offset))
    assert run.success
    e = error_state(run.states, ref.states)
    distance = np.linalg.norm(e[:, 0:3], axis=1)
    assert distance[0] == pytest.approx(1.0, rel=1e-9)
    # the error dies out: measured 0.05 m at the middle and 6e-4 m at the end of 38 s
    assert distance[len(distance) // 2] < 0.2
    assert distance[-1] < 5e-3
    assert np.abs(e[-1, 5]) < np.deg2rad(0.5)


def test_cvodes_flight_agrees_with_an_independent_flight(torpedo_plan) -> None:  # type: ignore[no-untyped-def]
    plant, plan = torpedo_plan
    vehicle, actuators = plant.vehicle, plant.actuators
    nominal = plan.tracking_verification.nominal
    final, _ = fly_closed_loop(
        vehicle.metric, vehicle.drag, actuators.fields, plan.tracking, plan.start_pose
    )
    dp, da = se3_distance(final, plan.goal_pose)
    # both integrate the same law, to rtol 1e-8 and 1e-10: measured 1e-7 m apart
    assert dp == pytest.approx(nominal.final_position_error_m, abs=1e-6)
    assert da == pytest.approx(nominal.final_attitude_error_rad, abs=1e-6)


def test_saturation_is_reported_and_gentle_weights_saturate_less() -> None:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    plant = Plant(vehicle, actuators, "viscous")
    plan = plan_motion(plant, START, _pose(20, 0, 10, 0), Limits(2, 0.5))
    verification = plan.tracking_verification
    offset = verification.case("initial_offset")
    assert offset is not None and offset.success
    # the 0.5 m, 5 deg offset at the start asks for more rudder than 10 N gives at first
    assert 0.0 < offset.saturated_fraction < 0.5
    assert offset.peak_control_fraction == pytest.approx(1.0)
    # recomputed from the states: the fraction of sample intervals clipped
    ctrl = design_tracking(plant, plan.samples)
    again = verify_tracking(plant, ctrl, plan.goal_pose, VerificationOptions())
    assert again.case("initial_offset").saturated_fraction == pytest.approx(  # type: ignore[union-attr]
        offset.saturated_fraction
    )


def test_a_fully_actuated_plan_in_the_ideal_fluid_is_flown() -> None:
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, (1, 2, 3, 4, 5, 6))
    goal = se3_from_parts(euler_zyx_to_rotation(0.1, -0.1, 0.6), [8.0, 3.0, 12.0])
    plan = plan_motion(Plant(vehicle, actuators, "ideal"), START, goal, Limits(1.0, 0.5))
    assert plan.planned, plan.reason
    nominal = plan.tracking_verification.nominal
    # measured 7e-5 m and 1e-5 rad after settling
    assert nominal.final_position_error_m < 1e-3
    assert nominal.final_attitude_error_rad < 1e-3


def test_plans_in_threads_build_their_casadi_functions_safely() -> None:
    """The service plans in threads; casadi's construction is not thread-safe (two
    threads building at once aborted the process).  Distinct bounds make every thread
    build its own functions at the same time."""
    from concurrent.futures import ThreadPoolExecutor

    vehicle = remus100_paper()

    def one(k: int) -> str:
        bounds = [20.0 + k, 10.0 + k]
        actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=bounds)
        goal = _pose(15.0 + k, 0.0, 10.0, 0.0)
        return plan_motion(Plant(vehicle, actuators, "viscous"), START, goal, Limits(2, 0.5)).status

    with ThreadPoolExecutor(max_workers=4) as pool:
        statuses = list(pool.map(one, range(8)))
    assert statuses == ["planned"] * 8


def test_the_law_in_other_units_gives_the_same_commands_scaled(torpedo_plan) -> None:  # type: ignore[no-untyped-def]
    # a positive diagonal scaling commutes with the clip: in_units(s).command = s command,
    # saturated or not (the offsets below push both inputs past their bounds)
    plant, plan = torpedo_plan
    controller = plan.tracking
    s = np.array([0.25, 180.0 / np.pi])
    scaled = controller.in_units(s)
    rng = np.random.default_rng(3)
    ref = controller.reference
    saturated = 0
    for t in np.linspace(ref.t_s[0], ref.t_s[-1] + 1.0, 25):
        x_ref, _ = controller.reference_at(float(t))
        x = state_from_error(x_ref, rng.normal(scale=[2, 2, 2, 0.3, 0.3, 0.3, 1, 1, 1, 1, 1, 1]))
        u = controller.command(float(t), x)
        saturated += int(np.any(np.abs(u) >= controller.max_controls))
        # a positive scaling commutes with the clip, to rounding: 1.5e-15 measured on three
        # plans; 1e-14 failed on rounding when another plan was chosen
        np.testing.assert_allclose(scaled.command(float(t), x), s * u, rtol=2e-14, atol=0)
    assert saturated > 5  # the clip was exercised (measured: all 25)
    with pytest.raises(ValueError):
        controller.in_units([1.0, -1.0])


def test_a_reference_ending_in_motion_runs_on_in_a_straight_line() -> None:
    from models.trajectory import Trajectory
    from tracking.lqr import continued_state, ends_moving

    q = np.array([np.cos(0.3), 0.0, 0.0, np.sin(0.3)])  # yawed 0.6 rad
    ref = Trajectory(
        t_s=np.array([0.0, 1.0]),
        position=np.array([[0.0, 0.0, 5.0], [1.0, 0.0, 5.0]]),
        quaternion=np.array([q, q]),
        velocity=np.array([[1.5, 0.1, 0, 0, 0, 0], [1.5, 0.1, 0, 0, 0, 0]]),
        controls=np.zeros((2, 1)),
    )
    assert ends_moving(ref)
    after = continued_state(ref, 2.0)
    # 2 s of the body velocity (1.5, 0.1) m/s rotated by the yaw into NED
    c, s = np.cos(0.6), np.sin(0.6)
    expected = np.array([1.0, 0.0, 5.0]) + 2.0 * np.array([1.5 * c - 0.1 * s, 1.5 * s + 0.1 * c, 0])
    np.testing.assert_allclose(after[0:3], expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(after[3:13], np.concatenate([q, ref.velocity[-1]]), atol=1e-15)
    at_rest = Trajectory(ref.t_s, ref.position, ref.quaternion, np.zeros((2, 6)), ref.controls)
    assert not ends_moving(at_rest)
    np.testing.assert_array_equal(continued_state(at_rest, 2.0)[0:3], ref.position[-1])


def _cases(plant: Plant, controller) -> list:  # type: ignore[no-untyped-def]
    from models.dynamics import DynamicsModel
    from tracking.closed_loop import Flight
    from tracking.verification import perturbed_vehicle

    x0 = controller.reference.states[0]
    offset = np.zeros(12)
    offset[1], offset[5] = 0.5, np.deg2rad(5.0)
    wrong = DynamicsModel(perturbed_vehicle(plant.vehicle, 1.2, 0.9), plant.actuators)
    still, drift = np.zeros(3), np.array([0.1, 0.05, 0.0])
    return [
        Flight(plant.dynamics, x0, still),
        Flight(wrong, x0, still),
        Flight(plant.dynamics, state_from_error(x0, offset), still),
        Flight(plant.dynamics, x0, drift),
    ]


def test_flights_flown_together_are_the_flights_flown_alone(torpedo_plan) -> None:  # type: ignore[no-untyped-def]
    """Four plants in one stacked CVODES run (tolerances over sqrt(4)) against each
    flown alone to rtol 1e-12 (the truth): together they are no less accurate than
    alone at the same rtol 1e-8.  Measured, together against alone: 2.2e-7 / 3.8e-7 m
    (nominal), 4.1e-4 / 8.0e-4 m (model error), 2.5e-6 / 2.8e-6 m (offset), 7.2e-6 /
    9.5e-6 m (current)."""
    from tracking.closed_loop import simulate_flights

    plant, plan = torpedo_plan
    controller = plan.tracking
    flights = _cases(plant, controller)
    together = simulate_flights(controller, flights, rtol=1e-8, atol=1e-8)
    assert len(together) == 4 and all(run.success for run in together)
    for flight, run in zip(flights, together, strict=True):
        truth = simulate_flights(controller, [flight], rtol=1e-12, atol=1e-12)[0].states
        alone = simulate_flights(controller, [flight], rtol=1e-8, atol=1e-8)[0].states
        gap = np.linalg.norm(run.states[:, 0:3] - truth[:, 0:3], axis=1).max()
        gap_alone = np.linalg.norm(alone[:, 0:3] - truth[:, 0:3], axis=1).max()
        assert gap <= 1.5 * gap_alone + 1e-7
        assert gap < 4e-3
        np.testing.assert_allclose(np.linalg.norm(run.states[:, 3:7], axis=1), 1.0, atol=1e-12)
    # the cases differ from each other: nothing was flown once and copied
    for run in together[1:]:
        assert np.linalg.norm(run.states[:, 0:3] - together[0].states[:, 0:3], axis=1).max() > 1e-3


def test_a_flight_that_blows_up_does_not_take_the_others_with_it(torpedo_plan, capfd) -> None:  # type: ignore[no-untyped-def]
    from tracking.closed_loop import Flight, simulate_flights

    plant, plan = torpedo_plan
    controller = plan.tracking
    flights = _cases(plant, controller)[:2]
    broken = controller.reference.states[0].copy()
    broken[7:13] = np.nan  # the right-hand side fails at its first call
    flights.append(Flight(plant.dynamics, broken, np.zeros(3)))
    runs = simulate_flights(controller, flights, rtol=1e-8, atol=1e-8)
    assert [run.success for run in runs] == [True, True, False]
    assert "CVODES" in runs[2].message or "non-finite" in runs[2].message
    for flight, run in zip(flights[:2], runs[:2], strict=True):
        alone = simulate_flights(controller, [flight], rtol=1e-8, atol=1e-8)[0]
        np.testing.assert_array_equal(run.states, alone.states)  # flown alone, as said
    # a flight that spins up (1000 rad/s) runs out of steps: the failure is the
    # result's message, and SUNDIALS prints nothing of its own to the process's stderr
    # (it printed "At t = 0.00517, mxstep steps taken before reaching tout." into the
    # CLI's output and the service's log)
    spun = controller.reference.states[0].copy()
    spun[7:13] = [1e3, 0.0, 0.0, 1e3, 1e3, 1e3]
    capfd.readouterr()
    run = simulate_closed_loop(plant.dynamics, controller, spun, rtol=1e-8, atol=1e-8)
    assert not run.success and "CV_TOO_MUCH_WORK" in run.message
    assert "mxstep" not in capfd.readouterr().err


def test_a_flown_plan_whose_disturbed_cases_diverge_says_it_is_not_robust() -> None:
    # the survey turn-around of the schema's survey (lanes 24.1 m apart, 2.5 m/s,
    # 0.5 rad/s): its fastest plan is three motions in reverse, flown nominally to
    # 0.4 mm, but a 20 % drag error sends it 20 m off (measured) and the 0.5 m offset
    # 42 m.  Without the preference for robust plans: planned, the reason saying so
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    plant = Plant(vehicle, actuators, "viscous")
    goal = _pose(0.0, 24.1137, 10.0, 180.0)
    fastest = TrackingOptions(prefer_robust=False)
    plan = plan_motion(plant, START, goal, Limits(2.5, 0.5), PlanOptions(tracking=fastest))
    assert plan.planned, plan.reason
    model_error = plan.tracking_verification.cases[1]
    assert model_error.name == "model_error" and model_error.final_position_error_m > 5.0
    assert "not robust: model error ends" in plan.reason
    assert plan.tracking_verification.robust is False
    # the independent flight (Kirchhoff's equations, DOP853, the law written out) of the
    # perturbed model diverges as well: the claim is the physics', not the integrator's
    from tracking.verification import FRAGILE_M, perturbed_vehicle

    wrong = perturbed_vehicle(vehicle, 1.2, 0.9)
    final, _ = fly_closed_loop(wrong.metric, wrong.drag, actuators.fields, plan.tracking, START)
    dp, _ = se3_distance(final, plan.goal_pose)
    assert dp > 5.0
    # across the default uncertainty box no plan tried holds (the margins of the plans
    # in reverse reach 0.6 to 0.7 of it, measured): the answer is the plan of the
    # largest margin, robust false, and it says so
    best = plan_motion(plant, START, goal, Limits(2.5, 0.5))
    assert best.planned and best.tracking_verification.robust is False
    assert "this one has the largest margin" in best.reason
    assert 0.0 < best.tracking_verification.margin.fraction < 1.0
    # over half the box the planner passes the fastest over for the fastest plan that
    # holds under every case (29.7 s, measured: the model error ends 0.45 m off), and
    # says so
    half_box = VerificationOptions(uncertainty=UncertaintyBox().scaled(0.5))
    half = TrackingOptions(verification=half_box)
    robust = plan_motion(plant, START, goal, Limits(2.5, 0.5), PlanOptions(tracking=half))
    assert robust.planned and robust.tracking_verification.robust is True
    assert robust.total_duration_s > plan.total_duration_s
    assert "not robust" in robust.reason and "faster plan(s)" in robust.reason
    assert f"the fastest, {plan.total_duration_s:.4g} s" in robust.reason
    assert robust.tracking_verification.margin.fraction >= 1.0
    # and the independent flight of the perturbed model holds it too (the oracle flies
    # the reference without the settling, so it is held to the metre of FRAGILE_M)
    final, _ = fly_closed_loop(wrong.metric, wrong.drag, actuators.fields, robust.tracking, START)
    dp, _ = se3_distance(final, robust.goal_pose)
    assert dp < FRAGILE_M
    # the straight plan's cases all hold: no such words
    straight = plan_motion(plant, START, _pose(20.0, 0.0, 10.0, 0.0), Limits(2.0, 0.5))
    assert straight.planned and "not robust" not in straight.reason
    assert straight.tracking_verification.robust is True


def test_when_no_flown_plan_tried_is_robust_the_largest_margin_is_the_answer() -> None:
    # the same turn-around, searched exhaustively: the three fastest exact plans are in
    # reverse, the first and third flown only nominally (20 m and 5.8 m off with the
    # model error, measured), the second not flown at all (0.52 m from the goal); flown
    # slower and with heavier gains, none holds across the box either
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"), "viscous")
    goal = _pose(0.0, 24.1137, 10.0, 180.0)
    plan = plan_motion(
        plant, START, goal, Limits(2.5, 0.5), PlanOptions(exhaustive=True, max_verifications=3)
    )
    assert plan.planned and plan.tracking_verification.robust is False
    assert plan.reason.endswith("tried; this one has the largest margin)")
    assert "preferred" not in plan.reason
    # without the preference: the fastest flown plan, whose margin is no larger
    options = TrackingOptions(prefer_robust=False)
    fastest = plan_motion(
        plant,
        START,
        goal,
        Limits(2.5, 0.5),
        PlanOptions(exhaustive=True, max_verifications=3, tracking=options),
    )
    assert fastest.total_duration_s <= plan.total_duration_s
    margin = plan.tracking_verification.margin.fraction
    assert fastest.tracking_verification.margin.fraction <= margin
