"""A refined survey keeps a robust kinematic turn-around rather than a refinement that
the closed loop flies only nominally, and says so; a refinement that is not robust is
accepted, with those words, where the kinematic turn is not robust either."""

from __future__ import annotations

from missions.refined_survey import TurnRefinementOptions, refine_survey_turns
from missions.survey import Survey, SurveyArea, SurveyOptions, plan_survey
from models.actuators import torpedo_inputs
from models.plant import Plant
from models.vehicle import remus100_paper
from ocp.options import RefineOptions
from planning.planner import Limits
from tracking import TrackingOptions
from tracking.verification import FRAGILE_M

# the port turn-around of the schema's GeoJSON survey (lanes 24.1137 m apart, 2.5 m/s,
# 0.5 rad/s): two lanes, the turn to port; 30 intervals, 0.1 s samples (a survey's)
SPACING_M = 24.1137
LIMITS = Limits(2.5, 0.5)
OPTIONS = TurnRefinementOptions(RefineOptions(intervals=30, sample_dt_s=0.1), max_speed_mps=2.5)


def _survey(prefer_robust: bool) -> tuple[Plant, Survey]:
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"), "viscous")
    area = SurveyArea(
        (0.0, 0.0, 10.0), 0.0, 100.0, SPACING_M, lane_spacing_m=SPACING_M, side="port"
    )
    tracking = TrackingOptions(prefer_robust=prefer_robust)
    return plant, plan_survey(
        plant, area, LIMITS, SurveyOptions(tracking=tracking, average_speed_mps=1.6)
    )


def test_a_robust_kinematic_turn_is_kept_over_a_refinement_that_is_not() -> None:
    plant, survey = _survey(prefer_robust=True)
    turn = survey.legs[1]
    assert turn.kind == "turn" and turn.plan.planned
    assert turn.plan.tracking_verification.robust is True  # the 29.7 s plan (measured)
    refined = refine_survey_turns(survey, plant, OPTIONS)
    (outcome,) = refined.turns
    tracked = outcome.result.tracking_verification
    # solved and flown nominally (measured 9.2e-4 m), but 4.2 m off with the model error
    assert outcome.result.status == "solved" and tracked.flown
    assert (
        tracked.robust is False and tracked.case("model_error").final_position_error_m > FRAGILE_M
    )
    assert outcome.status == "kept" and not outcome.refined
    assert "not robust: model error ends" in outcome.reason
    assert outcome.reason.endswith("the kinematic turn is kept")
    # the mission flies the kinematic turn: nothing is left without a flown trajectory,
    # its duration is the kinematic turn's, and the survey's refinement is partial (a
    # job would succeed: it fails only when no turn is refined or kept)
    assert refined.not_flown == () and refined.status == "partial"
    assert refined.leg_samples() == {}
    transects = sum(leg.plan.total_duration_s for leg in survey.legs if leg.kind == "transect")
    assert refined.total_duration_s == transects + turn.plan.total_duration_s


def test_a_refinement_not_robust_replaces_a_kinematic_turn_not_robust_either() -> None:
    plant, survey = _survey(prefer_robust=False)
    turn = survey.legs[1]
    assert turn.plan.planned and turn.plan.tracking_verification.robust is False  # 17.9 s
    refined = refine_survey_turns(survey, plant, OPTIONS)
    (outcome,) = refined.turns
    assert outcome.status == "refined" and refined.status == "refined"
    # measured: 16.4 m off with the model error
    assert outcome.result.tracking_verification.robust is False
    assert "; not robust: model error ends" in outcome.reason
