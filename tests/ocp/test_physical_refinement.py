"""Refinement on the physical REMUS 100 (propeller in rpm, rudder and stern planes).

The 30 m turn-around is flown forward with the fins, from the straight-run trim heading
north to the trim heading south 30 m east, in 40 s, energy (shaft power) objective.  It
must solve, keep every command within its bound and rate bound, fly forward throughout
(fins give no force at rest), reverse the heading, and its controls re-simulated open
loop must follow the refined path: within 0.5 m over the first 20 s (measured 0.12 m;
the straight run is open-loop unstable, so the error grows beyond).
"""

from __future__ import annotations

import numpy as np
import pytest

from models.dynamics import DynamicsModel, IntegrationOptions, simulate_piecewise_polynomial
from models.physical_actuators import RPM_PER_RAD_S, physical_actuator_set
from models.plant import Plant
from models.remus100 import nominal_speed_mps, propeller, remus100_vehicle, rudder, stern_planes
from models.se3 import quaternion_to_rotation
from models.trim import straight_run_trim, turned
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, RefinementProblem

FIN_RATE_DEG_S = 15.0


def forward_turnaround(lane_spacing_m: float = 30.0, duration_s: float = 40.0):  # type: ignore[no-untyped-def]
    vehicle = remus100_vehicle()
    parts = [
        propeller(),
        rudder(max_rate_deg_s=FIN_RATE_DEG_S),
        stern_planes(max_rate_deg_s=FIN_RATE_DEG_S),
    ]
    actuators = physical_actuator_set(vehicle, parts, reference_speed_mps=nominal_speed_mps())
    trim = straight_run_trim(DynamicsModel(vehicle, actuators), 1500 / RPM_PER_RAD_S)
    assert trim.residual < 1e-10
    start = turned(trim, np.array([0.0, 0.0, 10.0]), 0.0)
    goal = turned(trim, np.array([0.0, lane_spacing_m, 10.0]), np.pi)
    return RefinementProblem(Plant(vehicle, actuators), start, goal, Horizon.fixed(duration_s))


def test_the_turnaround_is_flown_forward_with_the_fins() -> None:
    problem = forward_turnaround()
    assert problem.has_rate_limits  # from the fins' rate limits
    result = refine(problem, RefineOptions(intervals=50))
    assert result.status == "solved", result.notes
    sigma = result.controls_on_intervals
    bounds = problem.actuators.max_controls
    assert np.all(np.abs(sigma) <= bounds * (1 + 1e-6))  # the solver tolerance, scaled
    h = result.horizon_s / 50
    rate = np.radians(FIN_RATE_DEG_S)
    assert np.all(np.abs(np.diff(sigma[:, 1:], axis=0)) <= rate * h + 1e-6)
    assert np.min(result.grid.velocity[:, 0]) > 0.5  # forward all the way (measured 0.97)
    assert np.max(np.abs(np.degrees(sigma[:, 1]))) > 10.0  # the rudder does the turning
    heading = quaternion_to_rotation(result.grid.quaternion[-1])[:, 0]
    assert heading[0] < -0.99
    model = DynamicsModel(problem.vehicle, problem.actuators)
    breaks = result.horizon_s * np.arange(51) / 50
    sim = simulate_piecewise_polynomial(
        model, problem.start, breaks, [u.reshape(-1, 1) for u in sigma],
        options=IntegrationOptions(rtol=1e-12, atol=1e-12, points_per_segment=1),
    )  # fmt: skip
    half = breaks <= 20.0
    miss = np.linalg.norm(sim.states[half, :3] - result.grid.position[half], axis=1)
    assert np.max(miss) < 0.5


def test_the_closed_loop_reports_its_fin_rates_against_the_limit() -> None:
    # the closed loop does not model the 15 deg/s rate limit (docs/tracking.md); it says
    # how fast the flown commands change: recomputed here from the flown states with the
    # numpy law, the settling's instant step at the end left out as the service does
    problem = forward_turnaround()
    result = refine(problem, RefineOptions(intervals=50))
    controller, nominal = result.tracking, result.tracking_verification.nominal
    assert controller is not None and nominal.success
    t_ref = controller.reference.t_s
    t_end = float(t_ref[-1])
    times = np.append(t_ref, [t_end + 1e-9 * t_end, t_end + 2.0])  # the settling's samples
    assert len(times) == len(nominal.states)
    u = np.array([controller.command(t, x) for t, x in zip(times, nominal.states, strict=True)])
    h = np.diff(times)
    keep = h > 1e-6 * t_end
    rates = np.abs(np.diff(u, axis=0))[keep] / h[keep, None]
    limits = np.asarray(problem.control_rates)
    fins = np.isfinite(limits)
    assert list(fins) == [False, True, True]  # the propeller has none
    expected = float(np.max(rates[:, fins] / limits[fins]))
    assert nominal.peak_rate_fraction == pytest.approx(expected, rel=1e-9)
    # above 1 (measured 1.74): the OCP bounds the step between its piecewise-constant
    # controls by the rate times the interval (0.8 s), and the law's linear
    # interpolation of the samples (0.5 s apart) makes that step within one sample
    # interval
    assert nominal.peak_rate_fraction > 1.0
