"""Public defaults, tolerances and unit conversions, pinned against their documented values.

A default nobody pins can change by orders of magnitude (a tolerance in radians where
degrees were meant) while every test passes its own values.  Each number here is the
one its documentation states (the docstring, the schema's description, docs/*.md,
named beside it); a conversion is checked against an independent one (``math``,
scipy's ``Rotation``), not against the module's own constant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import planning.planner as planner
from missions.survey import SurveyArea
from models.actuators import torpedo_inputs
from models.physical_actuators import DEG_PER_RAD, RPM_PER_RAD_S
from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import remus100_paper
from ocp.options import RefineOptions
from ocp.problem import PathLimits
from planning.planner import Limits, Motions, PlanOptions, assemble_plan
from planning.timescaling import peak_rate
from service.schemas.common import PoseSpec
from service.schemas.plans import PlanRequest
from service.schemas.refinements import RefineOptionsSpec, RefineRequest
from service.schemas.survey import SurveyRefineSpec, SurveyRequest
from service.schemas.tracking import TrackingSpec, TrackingWeightsSpec
from service.settings import Settings
from service.usecases.convert import to_pose
from service.usecases.refinement import refinement_problem
from service.usecases.survey import survey_lanes
from service.usecases.tracking_io import tracking_options
from tracking import TrackingOptions, TrackingTolerance, TrackingWeights, VerificationOptions
from tracking.verification import FRAGILE_M

DEG = math.pi / 180.0  # rad per degree, from math, not from the modules under test


# -- tracking --------------------------------------------------------------------------


def test_tracking_weights_are_the_documented_bryson_tolerances() -> None:
    # docs/tracking.md: "0.2 m, attitude 3 deg, speed 0.2 m/s, rate 10 deg/s"; the
    # control tolerance a fraction 1 of each bound
    w = TrackingWeights()
    assert w.position_m == 0.2
    assert w.attitude_rad == pytest.approx(3.0 * DEG, rel=1e-15)
    assert w.speed_mps == 0.2
    assert w.rate_radps == pytest.approx(10.0 * DEG, rel=1e-15)
    assert w.control_fraction == 1.0


def test_goal_tolerance_is_a_centimetre_and_a_tenth_of_a_degree() -> None:
    # tracking.verification.TrackingTolerance; docs/tracking.md (0.01 m, 0.1 deg)
    t = TrackingTolerance()
    assert t.position_m == 0.01
    assert t.attitude_rad == pytest.approx(0.1 * DEG, rel=1e-15)


def test_disturbance_cases_are_the_documented_ones() -> None:
    # docs/tracking.md's table: drag +20 %, added mass -10 %, the start 0.5 m to the side
    # and 5 deg of yaw off; settling 2 s; CVODES at rtol 1e-8 (the comment's choice);
    # a plan is fragile beyond 1 m (TrackingOptions, prefer_robust)
    v = VerificationOptions()
    assert v.disturbances is True
    assert v.drag_factor == 1.2 and v.added_mass_factor == 0.9
    assert v.initial_offset_m == 0.5
    assert v.initial_offset_rad == pytest.approx(5.0 * DEG, rel=1e-15)
    assert v.settle_s == 2.0 and v.rtol == 1e-8
    assert FRAGILE_M == 1.0 and TrackingOptions().prefer_robust is True


def test_the_api_tracking_defaults_are_in_degrees_and_become_the_library_s() -> None:
    # the schema's defaults, in the API's units (deg, deg/s) ...
    w = TrackingWeightsSpec()
    assert (w.position_m, w.attitude_deg, w.speed_mps, w.rate_degps, w.control_fraction) == (
        0.2, 3.0, 0.2, 10.0, 1.0,
    )  # fmt: skip
    s = TrackingSpec()
    assert (s.goal_tolerance_m, s.goal_tolerance_deg) == (0.01, 0.1)
    assert s.disturbances and s.prefer_robust and s.include_gains
    # ... and converted, exactly the library's own defaults (in rad, rad/s)
    assert tracking_options(TrackingSpec()) == TrackingOptions()
    assert tracking_options(None) == TrackingOptions()


def test_the_api_converts_non_default_tracking_degrees_to_radians() -> None:
    spec = TrackingSpec.model_validate(
        {
            "weights": {"attitude_deg": 6.0, "rate_degps": 36.0, "position_m": 0.3},
            "goal_tolerance_m": 0.05,
            "goal_tolerance_deg": 0.5,
        }
    )
    options = tracking_options(spec)
    assert options.weights.attitude_rad == pytest.approx(math.pi / 30, rel=1e-15)
    assert options.weights.rate_radps == pytest.approx(math.pi / 5, rel=1e-15)
    assert options.weights.position_m == 0.3
    tolerance = options.verification.tolerance
    assert tolerance.position_m == 0.05
    assert tolerance.attitude_rad == pytest.approx(math.pi / 360, rel=1e-15)


# -- the OCP ---------------------------------------------------------------------------


def test_refine_options_defaults_are_the_documented_ones() -> None:
    # ocp.options.RefineOptions's docstring (monotone first, the adaptive update then
    # MUMPS scaling 77 its fallbacks; scaling 0 first)
    o = RefineOptions()
    assert (o.intervals, o.degree, o.scheme, o.solver) == (50, 3, "radau", "ipopt")
    assert (o.tolerance, o.max_iterations, o.max_cpu_s, o.sample_dt_s) == (1e-6, 500, 30.0, 0.5)
    assert o.ipopt_mu_strategy == "monotone" and o.ipopt_fallback_mu_strategy == "adaptive"
    assert o.ipopt_mumps_scaling == 0 and o.ipopt_fallback_scaling == 77
    assert o.mu_init is None and o.verify and o.track
    # "the bound on the constraint violation for our solved status is max(10 tol, 1e-6)"
    assert o.violation_tolerance == pytest.approx(1e-5, rel=1e-15)
    assert RefineOptions(tolerance=1e-9).violation_tolerance == 1e-6


def test_the_api_refine_defaults_and_the_control_margin() -> None:
    # the schema's defaults (service/schemas/refinements.py) and docs/ocp.md: the API's
    # control_margin is 0.1, the library's PathLimits 0 (the whole bound)
    s = RefineOptionsSpec.model_validate({})
    assert (s.intervals, s.degree, s.scheme, s.objective, s.solver) == (
        50, 3, "radau", "energy", "ipopt",
    )  # fmt: skip
    assert (s.time_weight, s.max_cpu_s, s.max_iterations, s.tolerance) == (1.0, 30.0, 500, 1e-6)
    assert s.horizon_s is None and s.warm_start == "best" and s.control_margin == 0.1
    turns = SurveyRefineSpec.model_validate({})
    assert turns.warm_start == "plan" and turns.control_margin == 0.1
    assert PathLimits().control_margin == 0.0


def test_a_default_refine_request_reaches_the_library_with_the_api_s_values() -> None:
    # what the service hands the OCP: the schema's defaults, the speed limit as a path
    # bound, the margin 0.1 (not the library's 0)
    body = {
        "actuators": {"preset": "torpedo-surge-rudder", "max_controls": [20.0, 10.0]},
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [10.0, 0.0, 10.0]},
        "limits": {"max_speed_mps": 1.7, "max_angular_rate_radps": 0.5},
        "refine": {"horizon_s": 20.0, "warm_start": "none"},
    }
    setup = refinement_problem(RefineRequest.model_validate(body))
    o = setup.options
    assert (o.intervals, o.degree, o.scheme, o.solver, o.tolerance) == (
        50, 3, "radau", "ipopt", 1e-6,
    )  # fmt: skip
    assert (o.max_iterations, o.max_cpu_s) == (500, 30.0)
    assert o.tracking == TrackingOptions()
    limits = setup.problem.limits
    assert limits.control_margin == 0.1 and limits.max_speed_mps == 1.7
    assert limits.depth_band_m is None and limits.max_control_rates is None
    assert setup.problem.horizon.minimum_s == setup.problem.horizon.maximum_s == 20.0
    # the default sampling: 1/200 of the horizon, at least 0.05 s
    assert o.sample_dt_s == pytest.approx(0.1, rel=1e-15)


def test_physical_rate_limits_arrive_in_radians() -> None:
    # refine.max_control_rates for physical actuators: rpm/s and deg/s at the API
    body = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [10.0, 0.0, 10.0]},
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
        "refine": {"horizon_s": 20.0, "warm_start": "none", "max_control_rates": [300, 10, 5]},
    }
    rates = refinement_problem(RefineRequest.model_validate(body)).problem.limits.max_control_rates
    assert rates is not None
    np.testing.assert_allclose(
        rates, [300 * 2 * math.pi / 60, 10 * DEG, 5 * DEG], rtol=1e-15, atol=0
    )


# -- units of the physical actuators ----------------------------------------------------


def test_command_units_rpm_and_degrees() -> None:
    assert RPM_PER_RAD_S == pytest.approx(60 / (2 * math.pi), rel=1e-15)
    assert DEG_PER_RAD == pytest.approx(1 / DEG, rel=1e-15)
    actuators = remus100_actuators("remus100-fins", remus100_vehicle())
    # models/remus100.py: 1500 rpm the propeller's limit, 20 deg each fin pair's
    np.testing.assert_allclose(
        actuators.max_controls, [1500 * 2 * math.pi / 60, 20 * DEG, 20 * DEG], rtol=1e-15
    )
    np.testing.assert_allclose(actuators.to_api(actuators.max_controls), [1500, 20, 20], rtol=1e-15)
    np.testing.assert_allclose(actuators.from_api([1500, 20, 20]), actuators.max_controls)
    assert actuators.api_units == ("rpm", "deg", "deg")


# -- poses at the API --------------------------------------------------------------------


def test_euler_degrees_at_the_api_are_zyx_roll_pitch_yaw() -> None:
    # ZYX (roll, pitch, yaw) in degrees, body to NED (service/schemas/common.py)
    spec = PoseSpec.model_validate({"position": [1.0, 2.0, 3.0], "euler_deg": [10, 20, 30]})
    g = to_pose(spec, "start")
    expected = Rotation.from_euler("ZYX", [30, 20, 10], degrees=True).as_matrix()
    np.testing.assert_allclose(g[:3, :3], expected, atol=1e-15)
    np.testing.assert_array_equal(g[:3, 3], [1.0, 2.0, 3.0])
    # the quaternion (w, x, y, z), normalised if not unit
    spec = PoseSpec.model_validate({"position": [0, 0, 0], "quaternion": [2.0, 0, 0, 2.0]})
    expected = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(to_pose(spec, "goal")[:3, :3], expected, atol=1e-15)


# -- the planner -------------------------------------------------------------------------


def test_plan_request_defaults() -> None:
    body = {
        "actuators": {"preset": "torpedo-surge-rudder"},
        "start": {"position": [0, 0, 10]},
        "goal": {"position": [20, 0, 10]},
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    }
    r = PlanRequest.model_validate(body)
    assert (r.vehicle, r.fluid, r.profile, r.segment_budget, r.seed) == (
        "remus100-paper", "viscous", "cubic", 6, 0,
    )  # fmt: skip
    assert r.sample_dt_s is None and r.current_ned_mps == [0.0, 0.0, 0.0]
    assert r.tracking == TrackingSpec()


def test_profiles_peak_rates_are_the_polynomials_own() -> None:
    # s = 3 t^2 - 2 t^3: s'(1/2) = 3/2; s = 10 t^3 - 15 t^4 + 6 t^5: s'(1/2) = 15/8
    assert peak_rate("cubic") == pytest.approx(1.5, rel=1e-15)
    assert peak_rate("quintic") == pytest.approx(1.875, rel=1e-15)
    assert planner.SLOW_PLAN_FACTOR == 4.0


def _composed(goal_offset_m: float, goal_yaw_rad: float) -> planner.Plan:
    """A 20 m surge assembled from its displacement, against a goal moved by the given
    amounts: the composition reaches (20, 0, 10) level exactly."""
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20, 10]))
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    goal = se3_from_parts(
        euler_zyx_to_rotation(0.0, 0.0, goal_yaw_rad), [20.0, goal_offset_m, 10.0]
    )
    motions = Motions(np.array([[20.0, 0, 0, 0, 0, 0]]))
    return assemble_plan(plant, start, goal, motions, Limits(2.0, 0.5), PlanOptions(verify=False))


@pytest.mark.parametrize(
    ("offset_m", "yaw_rad", "status"),
    [
        pytest.param(0.0, 0.0, "planned", id="exact"),
        # the documented goal tolerances, 1e-6 m and 1e-6 rad, on both sides of each
        pytest.param(0.5e-6, 0.0, "planned", id="position-within"),
        pytest.param(2e-6, 0.0, "unreachable", id="position-beyond"),
        pytest.param(0.0, 0.5e-6, "planned", id="attitude-within"),
        pytest.param(0.0, 2e-6, "unreachable", id="attitude-beyond"),
        # the position reached but not the attitude, and the other way round: either
        # miss refuses the plan (an "and" in the rule would pass both)
        pytest.param(0.0, 0.1, "unreachable", id="attitude-missed-position-reached"),
        pytest.param(0.1, 0.0, "unreachable", id="position-missed-attitude-reached"),
    ],
)
def test_a_composition_must_reach_both_position_and_attitude(
    offset_m: float, yaw_rad: float, status: str
) -> None:
    assert planner.GOAL_TOLERANCE_M == 1e-6 and planner.GOAL_TOLERANCE_RAD == 1e-6
    plan = _composed(offset_m, yaw_rad)
    assert plan.status == status, plan.reason
    position_m, attitude_rad = plan.composition_error
    assert position_m == pytest.approx(offset_m, abs=1e-12)
    assert attitude_rad == pytest.approx(yaw_rad, abs=1e-12)


# -- the service's limits ----------------------------------------------------------------


def test_the_service_limits_are_the_documented_ones() -> None:
    # service/settings.py's descriptions: 200 intervals, an hour of horizon, 5000
    # samples, 4001 survey legs (2000 lanes), a 1 MB body, 100 jobs queued
    s = Settings()
    assert (s.max_intervals, s.max_horizon_s, s.max_samples) == (200, 3600.0, 5000)
    assert (s.max_survey_legs, s.max_body_bytes, s.max_queued_jobs) == (4001, 1_000_000, 100)


def test_a_survey_heading_in_degrees_runs_the_lanes_that_way() -> None:
    # area.heading_deg, "from north to east": 90 deg runs the first lane due east
    # (NED: +y), and the next lane lies to starboard of it (south, -x)
    body = {
        "actuators": {"preset": "torpedo-surge-rudder"},
        "area": {
            "origin_ned": [0.0, 0.0, 10.0],
            "heading_deg": 90.0,
            "length_m": 40.0,
            "width_m": 20.0,
            "lane_spacing_m": 20.0,
        },
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
    }
    lanes, origin = survey_lanes(SurveyRequest.model_validate(body))
    assert origin is None and isinstance(lanes, SurveyArea)
    assert lanes.heading_rad == pytest.approx(math.pi / 2, rel=1e-15)
    (a0, b0), (a1, _) = lanes.lane_poses()[:2]
    np.testing.assert_allclose(b0[:3, 3] - a0[:3, 3], [0.0, 40.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(a1[:3, 3] - a0[:3, 3], [-20.0, 40.0, 0.0], atol=1e-12)
