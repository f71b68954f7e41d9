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

from missions.lanes import LanePattern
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


def room_ahead_m(survey: Survey, pose: np.ndarray) -> float:
    """How far (m) the buffered area reaches ahead of ``pose`` along its heading: the
    length of the ray from the pose inside the region (shapely's intersection)."""
    area = survey.area
    assert isinstance(area, LanePattern)
    region = area.area.polygon.buffer(area.turn_around_distance_m)
    p, h = pose[:2, 3], pose[:2, 0] / np.linalg.norm(pose[:2, 0])
    ray = shapely.LineString([tuple(p), tuple(p + 1e4 * h)])
    return float(region.intersection(ray).length)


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
        # the rectangle's edges are square to the lanes: the box reaches along the lane
        # to the region's edge, the room the turn was left ahead of its start (to 1 mm:
        # the edges drawn in lat/lon are off square by 0.4 mm in the tangent plane)
        assert keep.relative[0] == pytest.approx(
            room_ahead_m(survey, leg.plan.start_pose), abs=1e-3
        )


def test_every_turn_keeps_inside_the_area_buffered_by_the_run_out(
    example: tuple[SurveyRequest, Survey, Plant],
) -> None:
    """Issue 27: every turn refines or is kept as a robust kinematic turn, and none, as
    the mission flies it, leaves the buffer.  Before, the turns began at the run-out's
    end, the buffer's edge: the kinematic turns swung 4.47 m past it, and the four
    south-to-north refinements, left no room ahead, backed round in reverse, were not
    flown (12.4 m off) and fell back to those kinematic turns."""
    request, survey, plant = example
    for leg in survey.legs:
        if leg.kind == "turn":
            # begun inside the run-out: the kinematic turn keeps in (measured 0.00 m,
            # begun 4.47 m before the run-out's end)
            assert outside_m(survey, leg.plan.samples.position) <= 0.05
            assert 0.0 < room_ahead_m(survey, leg.plan.start_pose) < 10.0
    refined = refine_survey_turns(survey, plant, turn_options(request))
    assert refined.solves == 2
    for turn in refined.turns:
        leg = survey.legs[turn.leg_index]
        assert turn.status in ("refined", "kept"), turn.reason
        flown = turn.result.dense.position if turn.refined else leg.plan.samples.position
        assert turn.result is not None
        assert outside_m(survey, flown) <= 0.05
        if turn.status == "kept":  # a robust kinematic turn, kept over a fragile one
            assert leg.plan.tracking_verification.robust is True
    assert sum(t.refined for t in refined.turns) >= 4  # measured: the four north turns


def test_the_keep_in_can_be_turned_off() -> None:
    # the uncertainty box at the nominal model: across the default box no kinematic turn
    # of this example holds, the turns are the plans of the largest margins, and their
    # refinements, warm started from them, kept inside without the keep-in too (0.0 m,
    # measured 2026-12-22); the turns chosen as before the box swing out
    body = copy.deepcopy(SurveyRequest.model_config["json_schema_extra"]["examples"][1])
    body["refine_turns"] = {"intervals": 40}
    nominal = {"drag_scale": [1.0, 1.0], "inertia_scale": [1.0, 1.0]}
    body.setdefault("tracking", {})["uncertainty"] = nominal
    request = SurveyRequest.model_validate(body)
    survey, plant, _ = build_survey(request)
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
    # the run-out; measured now: 10 of 10 refined in 5 solves (19 s), 2.2 mm at most
    # outside the buffer; the kinematic turns, begun inside the run-out, inside it too
    # (they left it by 4.5 m when begun at the run-out's end)
    from tests.missions.test_lanes import CONCAVE, lonlat_ring

    body = copy.deepcopy(SurveyRequest.model_config["json_schema_extra"]["examples"][1])
    body["area"]["geojson"] = {"type": "Polygon", "coordinates": [lonlat_ring(CONCAVE["L"][0])]}
    body["area"]["lane_spacing_m"] = 30.0
    body["refine_turns"] = {"intervals": 40}
    # the uncertainty box at the nominal model, as in the keep-in-off check above: with
    # the default box the kinematic turns chosen (the refinements' warm starts) differ,
    # and one of their refinements ends 0.0103 m off, just past the 0.01 m a refined
    # turn must arrive within (measured 2026-12-22); the keep-in is what this test checks
    nominal = {"drag_scale": [1.0, 1.0], "inertia_scale": [1.0, 1.0]}
    body.setdefault("tracking", {})["uncertainty"] = nominal
    request = SurveyRequest.model_validate(body)
    survey, plant, _ = build_survey(request)
    for leg in survey.legs:
        if leg.kind == "turn":
            assert outside_m(survey, leg.plan.samples.position) <= 0.05
    refined = refine_survey_turns(survey, plant, turn_options(request))
    assert len(refined.turns) == 10
    for turn in refined.turns:
        assert turn.refined, turn.reason
        assert turn.result is not None
        assert outside_m(survey, turn.result.dense.position) <= 0.05


def test_a_turn_begun_at_the_buffers_edge_backs_round_and_is_not_flown(
    example: tuple[SurveyRequest, Survey, Plant],
) -> None:
    """Why the four turns failed before: begun at the run-out's end, the buffer's edge,
    the keep-in leaves no room ahead, and the OCP's turn backs round in reverse (surge
    down to -1.9 m/s, measured), which the closed loop does not fly (12.4 m off).
    Begun inside the run-out, the same turn is flown forward and arrives."""
    from missions.refined_survey import _solve_turn
    from missions.survey import SurveyOptions, plan_survey
    from planning.planner import Limits
    from service.usecases.tracking_io import tracking_options

    request, survey, plant = example
    options = turn_options(request)
    assert request.limits is not None
    at_edge = plan_survey(
        plant,
        survey.area,
        Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps),
        SurveyOptions(
            average_speed_mps=request.average_speed_mps,
            tracking=tracking_options(request.tracking),
            keep_turns_in=False,
        ),
    )
    for label, planned in (("at the edge", at_edge), ("inside", survey)):
        leg = planned.legs[1]
        keep = turn_keep_in(planned, leg)
        status, reason, result = _solve_turn(plant, leg, options, keep)
        assert result is not None and result.status == "solved", reason
        surge = result.dense.states[:, 7]
        if label == "at the edge":
            assert keep is not None and keep.relative[0] < 1e-2  # no room ahead
            assert surge.min() < -1.0 and status == "failed", (surge.min(), reason)
        else:
            assert status == "refined", reason
