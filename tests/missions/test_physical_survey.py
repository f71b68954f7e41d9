"""Surveys on the physical REMUS 100 (``missions.physical_survey``): lanes on the cruise
trim, turns of trims and maneuvers; checked against the lanes' own geometry, the legs'
continuity, and an independent closed loop flying a leg that was placed by symmetry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from missions.physical_survey import plan_physical_survey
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
    survey = plan_physical_survey(plant, area(10.0))
    assert not survey.needs_refinement
    turns = [leg for leg in survey.legs if leg.kind == "turn"]
    wide = plan_physical_survey(plant, area(30.0))
    wide_turns = [leg for leg in wide.legs if leg.kind == "turn"]
    assert min(t.plan.total_duration_s for t in turns) > max(
        t.plan.total_duration_s for t in wide_turns
    )
