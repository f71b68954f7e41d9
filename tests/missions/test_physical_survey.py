"""Surveys on the physical REMUS 100 (``missions.physical_survey``): lanes on the cruise
trim, turns of trims and maneuvers; checked against the lanes' own geometry, the legs'
continuity, and an independent closed loop flying a leg that was placed by symmetry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from missions.physical_survey import plan_physical_survey, skip_lane_order
from missions.survey import SurveyArea
from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from planning.maneuvers.planner import PhysicalPlan
from tests.planning.test_maneuvers import _fly


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(remus100_vehicle(), remus100_actuators("remus100-fins"), "viscous")


@pytest.fixture(autouse=True)
def _shared_library(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    folder: Path = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    monkeypatch.setenv("AUVPLAN_MANEUVER_CACHE_DIR", str(folder))


def area(spacing_m: float) -> SurveyArea:
    return SurveyArea((0.0, 0.0, 10.0), math.radians(30.0), 150.0, 3 * spacing_m, spacing_m)


def test_lanes_are_flown_on_their_lines_and_legs_join(plant):
    survey = plan_physical_survey(plant, area(30.0))
    assert not survey.needs_refinement, survey.notes
    lanes = area(30.0).lane_poses()
    transects = [leg for leg in survey.legs if leg.kind == "transect"]
    assert len(transects) == len(lanes) == 4
    for leg, (a, b) in zip(transects, lanes, strict=True):
        plan = leg.plan
        assert isinstance(plan, PhysicalPlan) and plan.planned and plan.word == "S"
        # every sample on the lane's segment (the straight run's course is the lane):
        # measured 4.6e-14 m off it, 0 m at the start, 3.2e-14 m at the end; bounds ~10x
        p = plan.samples.position
        start, end = a[:3, 3], b[:3, 3]
        direction = (end - start) / np.linalg.norm(end - start)
        offset = (p - start) - np.outer((p - start) @ direction, direction)
        assert np.max(np.linalg.norm(offset, axis=1)) < 5e-13
        assert np.linalg.norm(p[0] - start) < 1e-13 and np.linalg.norm(p[-1] - end) < 3e-13
    for before, after in zip(survey.legs[:-1], survey.legs[1:], strict=True):
        end = before.plan.samples.states[-1]
        begin = after.plan.samples.states[0]
        assert np.linalg.norm(end[0:3] - begin[0:3]) < 3.5e-13  # measured 3.5e-14 m
        assert after.t_start_s == pytest.approx(before.t_start_s + before.plan.total_duration_s)
    for leg in survey.legs:
        assert leg.plan.tracking_verification is not None
        assert leg.plan.tracking_verification.robust, leg.plan.reason
    # congruent legs planned once: one transect and two turns
    assert "3 distinct legs" in survey.notes[0]


def test_a_leg_placed_by_symmetry_flies_with_its_gains(plant):
    """The second starboard turn (leg 5) is leg 1 moved: its gains, designed on leg 1's
    reference, hold it in an independent closed loop."""
    survey = plan_physical_survey(plant, area(30.0))
    moved = survey.legs[5].plan
    assert survey.legs[5].kind == "turn" and moved.word == survey.legs[1].plan.word
    assert moved.tracking is not None
    t_end = float(moved.samples.t_s[-1])
    x = _fly(plant, moved.tracking, t_end + 2.0)
    goal = moved.samples.states[-1]
    # the goal run on for 2 s along the straight run
    from scipy.spatial.transform import Rotation

    run_on = Rotation.from_quat(goal[3:7], scalar_first=True).apply(goal[7:10]) * 2.0
    miss = float(np.linalg.norm(x[0:3] - (goal[0:3] + run_on)))
    # the original's nominal case: 0.6 mm; this held-sample loop measured 1.2 mm; the
    # goal tolerance 1 cm
    assert miss < 0.01, miss


def test_lanes_closer_than_the_turn_take_the_longer_way(plant):
    # 10 m apart, the hard turn's diameter about 20 m: turns with a loop, all flown
    survey = plan_physical_survey(plant, area(10.0), skip_lanes=False)
    assert not survey.needs_refinement
    turns = [leg for leg in survey.legs if leg.kind == "turn"]
    wide = plan_physical_survey(plant, area(30.0))
    wide_turns = [leg for leg in wide.legs if leg.kind == "turn"]
    assert min(t.plan.total_duration_s for t in turns) > max(
        t.plan.total_duration_s for t in wide_turns
    )


@pytest.mark.parametrize("count", range(1, 40))
@pytest.mark.parametrize("min_span", [1, 2, 3, 5])
def test_the_skip_lane_order_flies_every_lane_once_and_spans_the_turn(
    count: int, min_span: int
) -> None:
    order = skip_lane_order(count, min_span)
    assert sorted(order) == list(range(count))  # every lane, once
    steps = [abs(a - b) for a, b in zip(order[:-1], order[1:], strict=True)]
    if count >= 2 * (min_span + 1):  # a block or more: every turn spans min_span lanes
        assert min(steps) >= min_span
    elif order != list(range(count)):  # fewer: one found by search spans it too
        assert min(steps) >= min_span
    if count == 5 and min_span == 2:  # 0, 2, 4, 1, 3 (found by hand)
        assert min(steps) >= 2
    if count == 4 and min_span == 3:  # none exists: only lanes 0 and 3 are 3 apart
        assert order == [0, 1, 2, 3]
    if min_span <= 1:
        assert order == list(range(count))


def _turned_deg(leg) -> float:
    from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx

    q = leg.plan.samples.quaternion
    yaw = np.unwrap([rotation_to_euler_zyx(quaternion_to_rotation(x))[2] for x in q])
    return math.degrees(abs(float(yaw[-1] - yaw[0])))


def test_lanes_closer_than_the_turn_are_flown_in_the_skip_lane_order(plant):
    """12 lanes 10 m apart, the turn's diameter 20.3 m: neighbour after neighbour, each
    turn-around loops (540 deg of heading); in the skip-lane order each one turns 180 deg
    (turn, run, turn) and the survey is shorter (measured 2210 s against 2627 s, 2619 m
    against 3073 m of path)."""
    wide = SurveyArea((0.0, 0.0, 10.0), math.radians(30.0), 150.0, 110.0, 10.0)
    looping = plan_physical_survey(plant, wide, skip_lanes=False)
    skipping = plan_physical_survey(plant, wide)
    assert not looping.needs_refinement and not skipping.needs_refinement
    turns = [leg for leg in skipping.legs if leg.kind == "turn"]
    loops = [leg for leg in looping.legs if leg.kind == "turn"]
    assert all(abs(_turned_deg(leg) - 180.0) < 1.0 for leg in turns)
    assert all(_turned_deg(leg) > 360.0 for leg in loops)
    assert skipping.total_duration_s < 0.9 * looping.total_duration_s

    def path_m(survey) -> float:
        return sum(
            float(np.sum(np.linalg.norm(np.diff(leg.plan.samples.position, axis=0), axis=1)))
            for leg in survey.legs
        )

    assert path_m(skipping) < 0.9 * path_m(looping)
    # the same lanes, each flown once, each transect on its lane's line (either way)
    lines = {frozenset(map(tuple, np.round([a[:2, 3], b[:2, 3]], 6))) for a, b in wide.lane_poses()}
    flown = [leg for leg in skipping.legs if leg.kind == "transect"]
    assert len(flown) == len(lines) == 12
    for leg in flown:
        assert leg.plan.word == "S"
        ends = frozenset(
            map(tuple, np.round([leg.plan.start_pose[:2, 3], leg.plan.goal_pose[:2, 3]], 6))
        )
        assert ends in lines
        lines.discard(ends)
    # every turn spans at least the diameter, and every leg joins the next
    for before, after in zip(skipping.legs[:-1], skipping.legs[1:], strict=True):
        gap = before.plan.samples.states[-1][0:3] - after.plan.samples.states[0][0:3]
        assert np.linalg.norm(gap) < 1e-6
    for leg in turns:
        assert np.linalg.norm(leg.plan.goal_pose[:2, 3] - leg.plan.start_pose[:2, 3]) > 20.3


def test_refined_turns_of_a_physical_survey_fly_from_trim_to_trim(plant):
    """Issue 25 item 6: ``refine_turns`` on the physical vehicle (refused before): each
    turn-around solved by the OCP from the lane's trim to the next lane's, warm-started
    from the library's turn, congruent turns solved once; a refined turn placed by
    symmetry flies with its gains in an independent closed loop (DOP853, the law in
    numpy)."""
    from missions.refined_survey import TurnRefinementOptions, refine_survey_turns
    from ocp.options import RefineOptions

    survey = plan_physical_survey(plant, area(30.0))
    options = TurnRefinementOptions(
        RefineOptions(intervals=40, sample_dt_s=0.1), max_speed_mps=None, control_margin=0.1
    )
    refined = refine_survey_turns(survey, plant, options)
    assert refined.solves == 2  # the two mirror images (measured: all 3 refined, 4 s)
    assert refined.status in ("refined", "partial") and not refined.not_flown
    for turn in refined.turns:
        leg = survey.legs[turn.leg_index]
        assert turn.status in ("refined", "kept"), turn.reason
        assert turn.result is not None and turn.result.warm_started
        if not turn.refined:
            continue
        ref, kin = turn.result.dense.states, leg.plan.samples.states
        # from the lane's trim exactly, onto the next lane's trim (the OCP's goal)
        assert np.max(np.abs(ref[0] - kin[0])) < 1e-9
        assert np.linalg.norm(ref[-1][0:3] - kin[-1][0:3]) < 1e-3
        assert np.max(np.abs(ref[-1][7:13] - kin[-1][7:13])) < 1e-3
    moved = refined.turn(5)
    assert moved is not None and moved.solved_for == 1 and moved.refined
    assert moved.result is not None and moved.result.tracking is not None
    tracking = moved.result.tracking
    t_end = float(tracking.reference.t_s[-1])
    x = _fly(plant, tracking, t_end + 2.0)
    goal = tracking.reference.states[-1]
    from scipy.spatial.transform import Rotation

    run_on = Rotation.from_quat(goal[3:7], scalar_first=True).apply(goal[7:10]) * 2.0
    miss = float(np.linalg.norm(x[0:3] - (goal[0:3] + run_on)))
    assert miss < 0.01, miss
    # the mission's time counts the refined turns' durations
    total = 0.0
    for leg in survey.legs:
        turn = refined.turn(leg.index)
        total += turn.duration_s if turn is not None and turn.refined else leg.plan.total_duration_s
    assert refined.total_duration_s == pytest.approx(total)


def test_a_drawn_areas_physical_turns_refine_inside_the_run_out_buffer():
    """The schema's GeoJSON survey on ``remus100``: the library's turns need 14.5 m past
    the area's edge, the run-out is 10 m, so begun at the lane's end (the whole run-out
    used) they still leave the buffer by 4.1 and 4.5 m, which the notes say with the
    run-out that would keep them in; refined with the keep-in every turn stays inside
    (measured: 8 of 8 refined in 2 solves, at most 8.8 mm outside, nominal closed loop
    0.5 mm).  Truth: shapely's distance from every sample to the buffered polygon."""
    import copy

    import shapely

    from missions.refined_survey import refine_survey_turns
    from service.schemas.survey import SurveyRequest
    from service.usecases.survey import build_survey, turn_options

    body = copy.deepcopy(SurveyRequest.model_config["json_schema_extra"]["examples"][1])
    body.update(vehicle="remus100", actuators={"preset": "remus100-fins"})
    body.pop("limits", None)
    body.pop("average_speed_mps", None)
    body["refine_turns"] = {"intervals": 40}
    request = SurveyRequest.model_validate(body)
    survey, plant, _ = build_survey(request)
    region = survey.area.area.polygon.buffer(10.0, quad_segs=256)

    def outside(position: np.ndarray) -> float:
        return float(np.max(shapely.distance(region, shapely.points(position[:, :2]))))

    turns = [leg for leg in survey.legs if leg.kind == "turn"]
    assert all(outside(leg.plan.samples.position) > 1.0 for leg in turns)
    assert any("a run-out of about 14.5 m keeps them in" in note for note in survey.notes)
    refined = refine_survey_turns(survey, plant, turn_options(request))
    assert refined.solves == 2 and refined.status == "refined"
    for turn in refined.turns:
        assert turn.refined and turn.result is not None, turn.reason
        assert outside(turn.result.dense.position) <= 0.05
        tracked = turn.result.tracking_verification
        assert tracked is not None and tracked.nominal.final_position_error_m < 0.01
