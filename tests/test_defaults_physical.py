"""The physical vehicle's defaults, bounds and units, pinned against their documentation.

``tests/test_defaults.py`` does this for the kinematic planner, tracking and the OCP;
this file for what came since (issue 30's first class, for ``models/trims.py``,
``planning/maneuvers/``, ``missions/physical_survey.py``,
``tracking/flight_integrator.py`` and ``service/auth.py``).  Each number is the one its
documentation states (``docs/remus100.md``, ``docs/tracking.md``,
``docs/deployment.md``, the docstrings, named beside it); degrees are converted with
``math``, not with the modules' own constants; an option's bounds are shown on both
sides (the edge accepted, just past it refused, naming the field).
"""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest

import models.trims as trims
import tracking.flight_integrator as flight_integrator
from missions.physical_survey import _key
from models.physical_actuators import PhysicalActuatorSet
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from planning.maneuvers.library import LibraryError, LibraryOptions
from planning.maneuvers.planner import PhysicalPlanOptions
from service.auth import PUBLIC_PATHS, REALM, ApiKeys
from service.settings import Settings
from tracking import VerificationOptions

DEG = math.pi / 180.0  # rad per degree, from math


# -- models/trims.py: docs/remus100.md, "How they are solved" and "The envelope" ----------


def test_the_trim_solver_s_documented_numbers() -> None:
    # "every equation ends below 1e-10", "in eight continuation steps", "scans them
    # 1 deg/s apart out to 60 deg/s either way"
    assert trims.RESIDUAL_TOLERANCE == 1e-10
    assert trims.CONTINUATION_STEPS == 8
    assert trims.TURN_SCAN_STEP_RAD_S == pytest.approx(1.0 * DEG, rel=1e-15)
    assert trims.TURN_SCAN_MAX_RAD_S == pytest.approx(60.0 * DEG, rel=1e-15)


def test_the_envelope_s_documented_defaults() -> None:
    # "control_margin, default 0.1, the refinements' default"; "pitch within 30 deg";
    # "turn rates scanned 1 deg/s apart, the last step bisected to 0.004 deg/s" (8
    # halvings: 1/256 deg/s); dives and climbs "0.05 m/s apart, bisected likewise"
    signature = inspect.signature(trims.envelope)
    assert signature.parameters["control_margin"].default == 0.1
    assert signature.parameters["max_pitch_deg"].default == 30.0
    assert trims.ENVELOPE_MAX_PITCH_DEG == 30.0
    assert trims.TURN_STEP_RAD_S == pytest.approx(1.0 * DEG, rel=1e-15)
    assert trims.DEPTH_RATE_STEP_MPS == 0.05
    halvings = inspect.signature(trims._farthest_fitting).parameters["halvings"].default
    assert 1.0 / 2**halvings == pytest.approx(0.004, abs=0.0005)  # deg/s of a 1 deg/s step


def test_a_turn_rate_below_1e_12_rad_s_is_a_straight_run() -> None:
    # STRAIGHT_RATE_RAD_S's comment: "a turn rate below this is a straight run (no
    # radius)"; on both sides of it, the radius from the horizontal speed directly
    state = np.zeros(13)
    state[3], state[7] = 1.0, 1.2  # level, heading north, 1.2 m/s ahead

    def trim(rate: float) -> trims.TrimSolution:
        return trims.TrimSolution(
            "trimmed", "", state, np.zeros(3), rate, 0.0, np.zeros(0), np.zeros(0, complex), ()
        )

    assert math.isinf(trim(0.9e-12).radius_m)
    assert trim(1.1e-12).radius_m == pytest.approx(1.2 / 1.1e-12, rel=1e-12)
    assert trim(-2.0 * DEG).radius_m == pytest.approx(1.2 / (2.0 * DEG), rel=1e-12)


# -- planning/maneuvers/: docs/remus100.md, "Plans from trims and maneuvers" ---------------


def test_the_library_s_documented_defaults() -> None:
    # "the cruise trim (cruise_rpm, default 1250 rpm; the margin control_margin, default
    # 0.1)", the turns "0.6 of the fastest turn within the margin", the gentle ones "0.2
    # of it", the dive "0.6 of the steepest straight dive", the climb "0.15 m/s", the
    # maneuvers "6 s for the turns, 10 s for the climb and dive, 5 collocation intervals
    # a second"
    o = LibraryOptions()
    assert (o.cruise_rpm, o.control_margin) == (1250.0, 0.1)
    assert (o.turn_fraction, o.gentle_turn_fraction, o.depth_rate_fraction) == (0.6, 0.2, 0.6)
    assert o.max_depth_rate_mps == 0.15
    assert (o.maneuver_s, o.depth_maneuver_s, o.intervals_per_s) == (6.0, 10.0, 5.0)
    # the planner's own options take the library's defaults and fly what they plan
    p = PhysicalPlanOptions()
    assert p.library == LibraryOptions() and p.verify is True


@pytest.mark.parametrize(
    ("field", "edge", "past"),
    [
        # LibraryOptions' docstring and checks: control_margin in [0, 1), the
        # fractions in (0, 1], durations, rates and interval densities > 0
        ("control_margin", 0.0, -1e-9),
        ("control_margin", 0.999, 1.0),
        ("turn_fraction", 1.0, 1.0 + 1e-9),
        ("turn_fraction", 1e-9, 0.0),
        ("gentle_turn_fraction", 1.0, 1.0 + 1e-9),
        ("depth_rate_fraction", 1.0, 1.0 + 1e-9),
        ("maneuver_s", 1e-9, 0.0),
        ("depth_maneuver_s", 1e-9, 0.0),
        ("max_depth_rate_mps", 1e-9, 0.0),
        ("intervals_per_s", 1e-9, 0.0),
        ("cruise_rpm", 1e-9, 0.0),
        ("cruise_rpm", 1e9, math.inf),
    ],
)
def test_the_library_options_bounds_on_both_sides(field: str, edge: float, past: float) -> None:
    # dataclasses.replace builds anew: __post_init__'s checks run
    assert getattr(dataclasses.replace(LibraryOptions(), **{field: edge}), field) == edge
    with pytest.raises(LibraryError) as error:
        dataclasses.replace(LibraryOptions(), **{field: past})
    assert error.value.field == field


# -- missions/physical_survey.py: "Congruent legs (the same planar displacement, to
# 1e-6 m and rad)" ---------------------------------------------------------------------


def test_congruent_legs_are_the_same_displacement_to_a_micrometre() -> None:
    def pose(north: float, east: float, heading_deg: float) -> np.ndarray:
        return se3_from_parts(euler_zyx_to_rotation(0, 0, heading_deg * DEG), [north, east, 10])

    # (the key rounds to 6 decimals: the values here sit 3.8e-7 or more inside their
    # rounding interval, so 3e-7 stays in it and 3e-6 leaves it)
    a, b = pose(0.0, 0.0, 0.0), pose(100.25, 20.5, 150.0)
    # the same displacement from elsewhere (turned by 90 deg and moved): congruent
    turned = se3_from_parts(euler_zyx_to_rotation(0, 0, 90 * DEG), [40.0, -7.0, 10.0])
    assert _key(turned @ a, turned @ b) == _key(a, b)
    assert _key(turned @ a, turned @ b) == (100.25, 20.5, 0.0, round(150.0 * DEG, 6))
    # 3e-7 m or rad off: the same key; 3e-6 off: another
    assert _key(a, pose(100.25 + 3e-7, 20.5, 150.0)) == _key(a, b)
    assert _key(a, pose(100.25 + 3e-6, 20.5, 150.0)) != _key(a, b)
    assert _key(a, pose(100.25, 20.5 - 3e-6, 150.0)) != _key(a, b)
    assert _key(a, pose(100.25, 20.5, 150.0 + 3e-7 / DEG)) == _key(a, b)
    assert _key(a, pose(100.25, 20.5, 150.0 + 3e-6 / DEG)) != _key(a, b)


# -- tracking/flight_integrator.py: docs/tracking.md, "compiled flights" --------------------


def test_the_compiled_flights_documented_integrator() -> None:
    # "Dormand and Prince's 8(5,3) ... rtol = atol = 1e-9 (VerificationOptions.
    # compiled_rtol)"; "FLIGHT_CHUNK (4096) intervals at a time"
    assert flight_integrator.METHOD == "dop853" and "dopri5" in flight_integrator.PAIRS
    assert flight_integrator.RTOL == 1e-9
    assert VerificationOptions().compiled_rtol == 1e-9
    assert flight_integrator.FLIGHT_CHUNK == 4096
    for function in (flight_integrator.fly_compiled, flight_integrator.flight_steps):
        parameters = inspect.signature(function).parameters
        assert parameters["rtol"].default == 1e-9 and parameters["method"].default == "dop853"
    # atol: None is rtol's value ("rtol = atol")
    assert inspect.signature(flight_integrator.fly_compiled).parameters["atol"].default is None


# -- service/auth.py: docs/deployment.md -------------------------------------------------


def test_the_keys_documented_defaults() -> None:
    # docs/deployment.md's table: AUVPLAN_MAX_JOBS_PER_KEY (20), AUVPLAN_METRICS_NEED_KEY
    # (true), AUVPLAN_RETRY_AFTER_S (10); "every path but /healthz, /readyz, /docs,
    # /redoc, /openapi.json and the documentation's static files", realm "auvplan"
    s = Settings()
    assert (s.max_jobs_per_key, s.metrics_need_key, s.retry_after_s) == (20, True, 10)
    assert s.api_keys is None and s.api_keys_file is None  # no keys: nothing checked
    assert PUBLIC_PATHS == {"/healthz", "/readyz", "/docs", "/redoc", "/openapi.json"}
    assert REALM == "auvplan"
    keys = ApiKeys(("0" * 64,), metrics_need_key=True)
    assert keys.enabled and not keys.is_public("/metrics") and not keys.is_public("/v1/plans")
    assert keys.is_public("/static/docs/redoc.standalone.js")
    assert ApiKeys(("0" * 64,), metrics_need_key=False).is_public("/metrics")
    assert not ApiKeys().enabled


# -- the API's physical plan fields reach the library (docs/remus100.md, README) ---------


def test_the_api_s_cruise_and_margin_reach_the_library() -> None:
    # POST /v1/plans with physical actuators: "cruise_rpm, default 1250 rpm; the margin
    # control_margin, default 0.1"; values other than the defaults pass on unchanged
    from service.schemas.plans import PlanRequest
    from service.usecases.convert import to_plant
    from service.usecases.physical_plan import physical_plan_options

    base = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
        "goal": {"position": [60.0, 15.0, 10.0], "euler_deg": [0, 0, 0]},
    }
    for fields, (rpm, margin) in (
        ({}, (1250.0, 0.1)),
        ({"cruise_rpm": 1300, "control_margin": 0.2}, (1300.0, 0.2)),
    ):
        request = PlanRequest.model_validate({**base, **fields})
        assert isinstance(to_plant(request).actuators, PhysicalActuatorSet)
        options = physical_plan_options(request)
        assert (options.library.cruise_rpm, options.library.control_margin) == (rpm, margin)
