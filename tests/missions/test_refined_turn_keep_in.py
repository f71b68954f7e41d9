"""Refined turns of a drawn area keep within the area buffered by the run-out.

Truth: shapely's distance from every sample of the refined (dense) trajectory to the
area buffered by the run-out, computed here from the area's polygon; the keep-in box's
half-planes against the turn's own ends."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import shapely

from missions.refined_survey import refine_survey_turns, turn_keep_in
from missions.survey import Survey
from models.plant import Plant
from service.schemas.survey import SurveyRequest
from service.usecases.survey import build_survey, turn_options


def geojson_example(**refine: object) -> SurveyRequest:
    body = copy.deepcopy(SurveyRequest.model_config["json_schema_extra"]["examples"][1])
    body["refine_turns"] = {"intervals": 40, **refine}
    return SurveyRequest.model_validate(body)


def outside_m(survey: Survey, position: np.ndarray) -> float:
    area = survey.area
    region = area.area.polygon.buffer(area.turn_around_distance_m)  # type: ignore[union-attr]
    return float(np.max(shapely.distance(region, shapely.points(position[:, :2]))))


@pytest.fixture(scope="module")
def example() -> tuple[SurveyRequest, Survey, Plant]:
    request = geojson_example()
    survey, plant, _ = build_survey(request)
    return request, survey, plant


def test_the_keep_in_box_holds_both_ends_of_every_turn(
    example: tuple[SurveyRequest, Survey, Plant],
) -> None:
    _, survey, _ = example
    for leg in survey.legs:
        if leg.kind != "turn":
            continue
        keep = turn_keep_in(survey, leg)
        assert keep is not None
        rows = np.asarray(keep.rows)
        for pose in (leg.plan.start_pose, leg.plan.goal_pose):
            assert np.all(rows[:, :2] @ pose[:2, 3] - rows[:, 2] <= 1e-6)
        # the rectangle's edges are square to the lanes: the run-out's end is the
        # region's edge, and the box reaches no further along the lane (to 1 mm: the
        # edges drawn in lat/lon are off square by 0.4 mm in the tangent plane)
        assert keep.relative[0] == pytest.approx(0.0, abs=1e-3)


def test_refined_turns_stay_inside_the_area_buffered_by_the_run_out(
    example: tuple[SurveyRequest, Survey, Plant],
) -> None:
    request, survey, plant = example
    # without the keep-in (as before) the refined turns at one end leave the region by
    # 3.35 m and the kinematic turns by 4.47 m (measured)
    refined = refine_survey_turns(survey, plant, turn_options(request))
    assert refined.solves == 2
    inside = 0
    for turn in refined.turns:
        leg = survey.legs[turn.leg_index]
        kinematic_out = outside_m(survey, leg.plan.samples.position)
        if turn.refined:
            assert turn.result is not None
            assert outside_m(survey, turn.result.dense.position) <= 0.05
            inside += 1
        else:
            # a turn that is not refined says why, and that its kinematic turn leaves
            assert turn.status == "failed" and turn.reason
            if kinematic_out > 0.05:
                assert "leaves the area buffered by the run-out" in turn.reason
    assert inside >= 4  # measured: the four south-to-north turns (the others: the
    # refinement stays in but its closed loop does not fly it: 12.4 m off)


def test_the_keep_in_can_be_turned_off(example: tuple[SurveyRequest, Survey, Plant]) -> None:
    request, survey, plant = example
    options = dataclasses.replace(turn_options(request), keep_in=False)
    refined = refine_survey_turns(survey, plant, options)
    worst = max(
        outside_m(survey, t.result.dense.position)
        for t in refined.turns
        if t.result is not None and t.result.dense is not None
    )
    assert worst > 1.0  # measured 3.35 m: what the keep-in prevents


@pytest.mark.slow
def test_the_issues_l_shaped_area_refines_every_turn_inside_the_buffer() -> None:
    # issue 27: on an L (400 m by 300 m, 30 m lanes, 10 m run-outs) 3 of 10 turns failed
    # to refine and the refined east-end turns swung 12.5 m past the edge, 2.5 m beyond
    # the run-out; measured now: 10 of 10 refined in 5 solves (77 s), 0.4 mm at most
    # outside the buffer (the kinematic turns: 4.5 m)
    from tests.missions.test_lanes import CONCAVE, lonlat_ring

    body = copy.deepcopy(SurveyRequest.model_config["json_schema_extra"]["examples"][1])
    body["area"]["geojson"] = {"type": "Polygon", "coordinates": [lonlat_ring(CONCAVE["L"][0])]}
    body["area"]["lane_spacing_m"] = 30.0
    body["refine_turns"] = {"intervals": 40}
    request = SurveyRequest.model_validate(body)
    survey, plant, _ = build_survey(request)
    refined = refine_survey_turns(survey, plant, turn_options(request))
    assert len(refined.turns) == 10
    for turn in refined.turns:
        assert turn.refined, turn.reason
        assert turn.result is not None
        assert outside_m(survey, turn.result.dense.position) <= 0.05
