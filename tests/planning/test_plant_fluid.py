"""The plant's fluid: a plan on ``Plant(vehicle, actuators, "ideal")`` is the plan of the
same vehicle with its drag removed explicitly, in the viscous fluid.

Two different routes through the code reach the same physics: the ideal fluid drops the
drag term from the decoupling analysis and the controls (the Levi-Civita connection) and
flies ``plant.model_vehicle``; the explicit vehicle keeps the viscous code path with a
drag of zero.  Everything a plan reports must agree, to rounding."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from models.actuators import coordinate_inputs, torpedo_inputs
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import remus100_paper
from planning.planner import Limits, Plan, PlanOptions, plan_motion

START = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
TOLERANCE = 1e-12  # measured: bit-for-bit equal (0.0) on this machine
# The nominal closed loop's figures (the last two) are flown by the compiled integrator
# once a plant's library is built and by CVODES before (tracking/compiled_rhs.py): the two
# plans' plants may be flown by different integrators when an earlier test has built
# one plant's library.  Measured: 2.6e-9 m apart then (0.0 when both fly the same way);
# the flights agree with a DOP853 reference to 1e-7 m or better.
FLOWN_TOLERANCE = 1e-7


def _figures(plan: Plan) -> list[float]:
    assert plan.verification is not None and plan.tracking_verification is not None
    v, nominal = plan.verification, plan.tracking_verification.nominal
    return [
        *plan.composition_error,
        plan.total_duration_s,
        v.final_position_error_m,
        v.final_attitude_error_rad,
        v.max_deviation_m,
        nominal.final_position_error_m,
        nominal.final_attitude_error_rad,
    ]


@pytest.mark.parametrize(
    ("inputs", "goal"),
    [
        # fully actuated: the single screw motion
        (
            lambda v: coordinate_inputs(v, range(1, 7), max_controls=[50.0] * 6),
            se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, 0.5), [20.0, 5.0, 13.0]),
        ),
        # surge and rudder: the turn-around, found by the search over the families
        (
            lambda v: torpedo_inputs(v, "torpedo-surge-rudder"),
            se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [0.0, 10.0, 10.0]),
        ),
    ],
    ids=["fully-actuated", "surge-rudder-turn"],
)
def test_an_ideal_fluid_plant_plans_as_the_drag_free_vehicle_in_the_viscous_fluid(
    inputs, goal
) -> None:
    vehicle = remus100_paper()
    assert np.all(vehicle.drag > 0)
    drag_free = dataclasses.replace(vehicle, drag=np.zeros(6))
    actuators = inputs(vehicle)
    limits = Limits(1.0, 0.5)
    ideal = plan_motion(Plant(vehicle, actuators, "ideal"), START, goal, limits)
    explicit = plan_motion(Plant(drag_free, actuators, "viscous"), START, goal, limits)
    assert ideal.status == explicit.status == "planned", (ideal.reason, explicit.reason)
    assert len(ideal.segments) == len(explicit.segments)
    planned, flown = slice(0, 6), slice(6, None)
    a, b = np.asarray(_figures(ideal)), np.asarray(_figures(explicit))
    np.testing.assert_allclose(a[planned], b[planned], rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(a[flown], b[flown], rtol=0, atol=FLOWN_TOLERANCE)
    scale = np.abs(explicit.samples.controls).max()
    np.testing.assert_allclose(
        ideal.samples.controls, explicit.samples.controls, rtol=0, atol=TOLERANCE * scale
    )
    # not a vacuous agreement: with its drag, the same vehicle's plan differs
    viscous = plan_motion(
        Plant(vehicle, actuators, "viscous"), START, goal, limits, PlanOptions(verify=False)
    )
    a, b = viscous.samples.controls, ideal.samples.controls
    assert a.shape != b.shape or not np.allclose(a, b, rtol=0, atol=1e-3 * scale)
