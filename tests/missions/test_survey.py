"""Lawnmower surveys and the paper's Section 6 mission, from first principles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from missions.survey import (
    PAPER_AVERAGE_SPEED_MPS,
    PAPER_TRANSECT_LENGTH_M,
    PAPER_TURN_FIELD,
    Survey,
    SurveyArea,
    SurveyOptions,
    paper_mission,
    plan_survey,
)
from models.actuators import coordinate_inputs, torpedo_inputs
from models.decoupling import check_candidate
from models.plant import Plant
from models.se3 import se3_distance, se3_exp
from models.vehicle import ModelError, remus100_paper
from planning.planner import Limits
from tests.planning.test_planner import oracle_segment_errors


@pytest.fixture(scope="module")
def paper_viscous() -> Survey:
    return paper_mission("viscous")


def test_lane_spacing_from_swath_and_overlap() -> None:
    area = SurveyArea((0.0, 0.0, 20.0), 0.0, 500.0, 100.0, swath_width_m=60.0, overlap=0.2)
    assert area.spacing_m == pytest.approx(48.0)
    # the fewest lanes from edge to edge no further apart than 48 m: 4 lanes, 33.3 m
    assert area.lane_count == 4
    assert area.lane_offset_m == pytest.approx(100.0 / 3)
    lanes = area.lane_poses()
    for k, (a, b) in enumerate(lanes):
        assert a[1, 3] == pytest.approx(k * 100.0 / 3)  # heading north, lanes to starboard (east)
        assert a[2, 3] == b[2, 3] == 20.0
        assert np.linalg.norm(b[:3, 3] - a[:3, 3]) == pytest.approx(500.0)
        # each lane heads from its start to its end
        np.testing.assert_allclose(a[:3, :3] @ [500.0, 0, 0], b[:3, 3] - a[:3, 3], atol=1e-9)


def test_direct_spacing_heading_and_port_side() -> None:
    area = SurveyArea((10.0, 5.0, 3.0), math.pi / 2, 100.0, 40.0, lane_spacing_m=20.0, side="port")
    assert area.lane_count == 3
    start = area.lane_poses()[1][0]
    # heading east, port is north: the second lane is 20 m north of the first, reversed
    np.testing.assert_allclose(start[:3, 3], [30.0, 105.0, 3.0], atol=1e-9)


@pytest.mark.parametrize("width", [1e-12, 2.75e-270, 10.0])
def test_an_area_narrower_than_the_spacing_has_a_lane_on_each_edge(width: float) -> None:
    # found by schemathesis: a width under 1e-9 spacings gave one lane and a division by
    # zero in the lane offset
    area = SurveyArea((0.0, 0.0, 5.0), 0.0, 100.0, width, lane_spacing_m=50.0)
    assert area.lane_count == 2
    assert area.lane_offset_m == width
    (a0, _), (a1, _) = area.lane_poses()
    assert a1[1, 3] - a0[1, 3] == width  # the second lane on the far (starboard) edge


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"lane_spacing_m": -1.0}, "area.lane_spacing_m"),
        ({}, "area.lane_spacing_m"),
        ({"swath_width_m": 50.0, "overlap": 1.0}, "area.overlap"),
        ({"lane_spacing_m": 5.0, "swath_width_m": 50.0}, "area.lane_spacing_m"),
    ],
)
def test_bad_areas_name_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ModelError) as info:
        SurveyArea((0.0, 0.0, 0.0), 0.0, 100.0, 50.0, **kwargs)  # type: ignore[arg-type]
    assert info.value.field == field


def test_paper_transects_are_exact_6250_s_surges(paper_viscous: Survey) -> None:
    transects = [leg for leg in paper_viscous.legs if leg.kind == "transect"]
    assert len(transects) == 2 and len(paper_viscous.legs) == 3
    assert PAPER_TRANSECT_LENGTH_M / PAPER_AVERAGE_SPEED_MPS == pytest.approx(6250.0)
    for leg in transects:
        plan = leg.plan
        assert plan.status == "planned" and not leg.needs_refinement
        (segment,) = plan.segments
        np.testing.assert_allclose(segment.field, [1, 0, 0, 0, 0, 0], atol=1e-15)
        assert segment.extent == pytest.approx(10_000.0)
        assert segment.duration_s == pytest.approx(6250.0)
        assert np.all(segment.coefficients[1] == 0.0)  # the rudder stays still (eq. 44)
        assert plan.tracking_verification is not None and plan.tracking_verification.flown
        # peak speed of the cubic 1.5 L / T = 2.4 m/s, within the 2.5 m/s limit
        assert np.abs(plan.samples.velocity[:, 0]).max() <= 2.4 + 1e-9


def test_paper_turn_is_not_decoupling_in_either_fluid() -> None:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    # V2 = (0.2, 0.1, 0, 0, 0, -1) is not even 10 T5 for any one rudder angle (T5 has
    # u : v : r = cos a / m1 : sin a / m2 : -d sin a / j3); with the preset's angle it
    # leaves span Y by 0.5 %, and nabla~_V V leaves span Y in both fluids
    for fluid in ("viscous", "ideal"):
        check = check_candidate(Plant(vehicle, actuators, fluid), np.array(PAPER_TURN_FIELD))
        assert not check.decoupling
        assert check.span_residual > 1e-3
        assert check.residual > 1e-5


def test_paper_turn_the_physics_allows(paper_viscous: Survey) -> None:
    # The exact turn-arounds of surge and rudder in the viscous fluid turn in reverse
    # (the rays surge < 0 with sway and yaw).  The kinematic turn is exact; its forward
    # surge after a reverse turn is open-loop unstable, so the open-loop replay misses,
    # but the closed loop flies it: no refinement needed.
    turn = paper_viscous.legs[1]
    assert turn.kind == "turn"
    plan = turn.plan
    assert plan.segments, "an exact kinematic turn exists"
    g = plan.start_pose.copy()
    for s in plan.segments:
        g = g @ se3_exp(s.extent * s.field)
    dp, da = se3_distance(g, plan.goal_pose)
    assert dp < 1e-6 and da < 1e-6
    turning = [s for s in plan.segments if abs(s.field[5]) > 1e-12]
    assert turning and all(s.field[0] < 0 and s.unusual for s in turning)
    assert not turn.needs_refinement and paper_viscous.needs_refinement == ()
    assert plan.tracking is not None and plan.tracking.open_loop_growth_per_s > 1.0
    assert plan.verification is not None and plan.verification.final_position_error_m > 0.1
    assert plan.tracking_verification is not None and plan.tracking_verification.flown
    # each segment on its own, from rest, is followed exactly by Kirchhoff's equations:
    # the miss comes from amplification across segments, not from wrong controls
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    for dp, da in oracle_segment_errors(vehicle, actuators, "viscous", plan):
        assert dp < 1e-8 and da < 1e-8
    # the legs follow each other in time
    assert paper_viscous.legs[2].t_start_s == pytest.approx(6250.0 + plan.total_duration_s)


def test_fully_actuated_survey_is_exact_and_reuses_congruent_legs() -> None:
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, range(1, 7))
    area = SurveyArea((0.0, 0.0, 5.0), 0.4, 60.0, 20.0, lane_spacing_m=10.0)
    # viscous: the steady turn (surge + yaw) is damped by the yaw drag and verifies; in
    # the ideal fluid the same exact screw is open-loop unstable and is rejected
    survey = plan_survey(Plant(vehicle, actuators, "viscous"), area, Limits(1.0, 0.3))
    assert survey.exact and len(survey.legs) == 5
    t = 0.0
    for leg in survey.legs:
        assert leg.plan.status == "planned"
        assert leg.t_start_s == pytest.approx(t)
        t += leg.plan.total_duration_s
        dp, da = se3_distance(
            leg.plan.start_pose @ se3_exp(leg.plan.segments[0].extent * leg.plan.segments[0].field),
            leg.plan.goal_pose,
        )
        assert dp < 1e-6 and da < 1e-6
    assert survey.total_duration_s == pytest.approx(t)
    # the two turns to starboard and to port mirror each other: equal durations
    assert survey.legs[1].plan.total_duration_s == pytest.approx(
        survey.legs[3].plan.total_duration_s
    )


def test_surge_only_survey_flags_the_turns() -> None:
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, [1])
    area = SurveyArea((0.0, 0.0, 5.0), 0.0, 50.0, 10.0, lane_spacing_m=10.0)
    survey = plan_survey(Plant(vehicle, actuators, "viscous"), area, Limits(1.0, 0.3))
    assert survey.needs_refinement == (1,)
    turn = survey.legs[1]
    assert turn.plan.status == "unreachable" and not turn.plan.segments
    assert all(leg.plan.status == "planned" for leg in survey.legs if leg.kind == "transect")


@pytest.mark.parametrize("speed", [0.0, 1e-308, math.inf, math.nan])
def test_average_speed_must_give_a_finite_duration(speed: float) -> None:
    # found by schemathesis: 1e-308 m/s made the time scaling overflow to NaN
    v = remus100_paper()
    area = SurveyArea((0.0, 0.0, 5.0), 0.0, 100.0, 20.0, lane_spacing_m=20.0)
    with pytest.raises(ModelError) as info:
        plan_survey(
            Plant(v, coordinate_inputs(v, range(1, 7)), "viscous"),
            area,
            Limits(1.0, 0.3),
            SurveyOptions(average_speed_mps=speed),
        )
    assert info.value.field == "average_speed_mps"
