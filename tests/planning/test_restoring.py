"""The restoring forces balanced in a kinematic plan's feedforward (planning.restoring).

Truths used: Fossen's restoring wrench in roll and pitch (tests.oracles.fossen_restoring,
not models.vehicle's), the independent closed-loop flight of tests.oracles (Kirchhoff's
equations with Fossen's restoring forces, DOP853, the law written out), and the planned
attitude ``R_j exp(f(tau) omega)`` of the motions themselves.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from models.actuators import torpedo_inputs
from models.dynamics import rest_state, simulate_piecewise_polynomial
from models.plant import Plant
from models.se3 import (
    euler_zyx_to_rotation,
    quaternion_to_rotation,
    rotation_to_quaternion,
    se3_distance,
    se3_exp,
    se3_from_parts,
)
from models.vehicle import remus100_paper, remus100_righting
from planning.planner import Limits, plan_motion
from planning.restoring import gravity_feedforward
from planning.timescaling import profile_polynomial
from tests.oracles import fly_closed_loop, fossen_restoring
from tracking import design_tracking

LIMITS = Limits(1.0, 0.5)
START = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])


def pose(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    return se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.deg2rad(yaw_deg)), [x, y, z])


def euler_roll_pitch(R: np.ndarray) -> tuple[float, float]:
    return float(np.arctan2(R[2, 1], R[2, 2])), float(-np.arcsin(np.clip(R[2, 0], -1, 1)))


def test_the_feedforward_balances_a_righting_moment_the_inputs_reach() -> None:
    # C_G 2 cm below C_B, a propeller with roll, pitch and yaw fins: the motions pitch,
    # roll and yaw the vehicle, the righting moment (roll and pitch) is in the span of
    # the inputs all along, so the compensated motions are exact on the full dynamics
    vehicle = remus100_righting()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-roll-pitch-yaw")
    plant = Plant(vehicle, actuators, "viscous")
    goal = pose(-10.0, 20.0, 6.0, 120.0)
    plan = plan_motion(plant, START, goal, LIMITS)
    assert plan.status == "planned", plan.reason
    assert "cannot balance" not in plan.reason
    samples = plan.samples
    extra = samples.controls - plan.controls(samples.t_s)
    R = quaternion_to_rotation(samples.quaternion)
    # G Y dsigma + (Fossen's restoring wrench) = 0 at every sample, to rounding
    wrench = np.array(
        [
            fossen_restoring(
                vehicle.weight_n,
                vehicle.buoyancy_n,
                vehicle.cg_m,
                vehicle.cb_m,
                *euler_roll_pitch(r),
            )
            for r in R
        ]
    )
    assert np.abs(wrench).max() > 1.0  # the plan does roll and pitch the vehicle (N m)
    balance = (vehicle.metric @ actuators.fields @ extra.T).T + wrench
    assert np.abs(balance).max() < 1e-9 * np.abs(wrench).max()
    # the independent flight with the restoring forces ends within the tolerance; the same
    # samples without the compensation do not (1 m off when measured)
    tol = plan.tracking_verification.tolerance
    restoring = (vehicle.weight_n, vehicle.buoyancy_n, vehicle.cg_m, vehicle.cb_m)
    final, _ = fly_closed_loop(
        vehicle.metric, vehicle.drag, actuators.fields, plan.tracking, START, restoring=restoring
    )
    assert se3_distance(final, goal)[0] < tol.position_m
    bare = dataclasses.replace(samples, controls=samples.controls - extra)
    uncompensated = design_tracking(plant, bare)
    final_bare, _ = fly_closed_loop(
        vehicle.metric, vehicle.drag, actuators.fields, uncompensated, START, restoring=restoring
    )
    assert se3_distance(final_bare, goal)[0] > 10 * tol.position_m


def test_a_vehicle_without_restoring_forces_keeps_the_polynomial_feedforward() -> None:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-roll-pitch-yaw")
    plan = plan_motion(Plant(vehicle, actuators, "viscous"), START, pose(-10, 20, 6, 120), LIMITS)
    assert np.array_equal(plan.samples.controls, plan.controls(plan.samples.t_s))


@pytest.mark.parametrize("fluid", ["viscous", "ideal"])
def test_the_open_loop_replay_flies_the_compensation(fluid: str) -> None:
    # a dive 3 m straight down by pitching 76 degrees, surging, pitching back: stable
    # enough open loop that the replay of an exact feedforward ends on the goal, as the
    # same plan does for the vehicle with C_G = C_B (1.6e-7 m measured), and 0.3 m off
    # without the compensation
    vehicle = remus100_righting()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-pitch-yaw")
    plant = Plant(vehicle, actuators, fluid)
    goal = pose(0.0, 0.0, 13.0, 0.0)
    plan = plan_motion(plant, START, goal, LIMITS)
    assert plan.status == "planned", plan.reason
    assert plan.verification is not None
    assert plan.verification.final_position_error_m < 1e-4
    x0 = rest_state(START[:3, 3], rotation_to_quaternion(START[:3, :3]))
    without = simulate_piecewise_polynomial(
        plant.dynamics, x0, plan.controls.breakpoints, plan.controls.coefficients
    )
    assert np.linalg.norm(without.states[-1, 0:3] - goal[:3, 3]) > 0.05


def test_the_replayed_gravity_direction_is_that_of_the_planned_attitude() -> None:
    # the replay's k(tau) from GravityFeedforward.parameters, by Rodrigues' formula, against
    # R_j exp(f(tau) omega)^T e3 of the motion itself
    vehicle = remus100_righting()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-roll-pitch-yaw")
    rng = np.random.default_rng(5)
    xis = [rng.normal(size=6) for _ in range(3)] + [np.zeros(6)]
    start = se3_from_parts(euler_zyx_to_rotation(0.3, -0.2, 1.0), [1.0, 2.0, 3.0])
    feed = gravity_feedforward(vehicle, actuators, start, xis, "quintic")
    f = profile_polynomial("quintic")
    g = start
    for j, xi in enumerate(xis):
        p = feed.parameters(j)
        m = actuators.size
        assert np.array_equal(p[: 3 * m], np.asarray(feed.gain).T.reshape(-1))
        across, normal, along = (
            p[3 * m : 3 * m + 3],
            p[3 * m + 3 : 3 * m + 6],
            p[3 * m + 6 : 3 * m + 9],
        )
        angle, coefficients = p[3 * m + 9], p[3 * m + 10 :]
        for tau in (0.0, 0.3, 0.77, 1.0):
            turned = angle * np.polynomial.polynomial.polyval(tau, coefficients)
            k = across * np.cos(turned) - normal * np.sin(turned) + along
            R = (g @ se3_exp(f(tau) * xi))[:3, :3]
            np.testing.assert_allclose(k, R.T @ [0.0, 0.0, 1.0], atol=1e-12)
        g = g @ se3_exp(xi)


def test_a_restoring_moment_no_input_reaches_is_named() -> None:
    # pitched and then yawed, the vehicle rolls relative to gravity, and the set has no
    # roll input: the righting roll moment is a disturbance, and the answer says so
    vehicle = remus100_righting()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-pitch-yaw")
    plan = plan_motion(Plant(vehicle, actuators, "viscous"), START, pose(20, 5, 13, 40), LIMITS)
    assert "the inputs cannot balance along the motions" in plan.reason
