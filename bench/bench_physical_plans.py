"""Benchmark: the physical REMUS 100's plans from trims and maneuvers (issue 25, item 7).

In one process, on ``remus100`` with ``remus100-fins`` at 1250 rpm (control margin 0.1):

1. the maneuver library built cold (an empty cache folder, nothing in memory): seconds,
   and how many OCP solves;
2. the library loaded from disk in a fresh process's place (memory cleared): seconds;
3. a 100 m waypoint transition (40 m aside, 5 m deeper) planned with the warm library,
   flown in closed loop (median of ``--repeats``), against the trim-to-trim refinement
   of the same transition as ``POST /v1/refinements`` runs it (``refine.trim_rpm``
   1250, N = 60, its horizon the planner's duration): the ratio (target >= 50);
4. a few more goals, each a plan's time and word;
5. the 100-lane, 10 km rectangle (30 m apart) surveyed on the physical vehicle, every
   leg flown in closed loop (congruent legs once): seconds (target under 10).

No timed assertion; run: ``.venv/bin/python bench/bench_physical_plans.py [--repeats R]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from planning.maneuvers import library as library_module
from planning.maneuvers.library import LibraryOptions, maneuver_library
from planning.maneuvers.planner import plan_physical

TARGET_RATIO = 50.0
START = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])


def pose(north: float, east: float, down: float, heading_deg: float) -> np.ndarray:
    rotation = euler_zyx_to_rotation(0.0, 0.0, math.radians(heading_deg))
    return se3_from_parts(rotation, [north, east, down])


def refinement_seconds(duration_s: float) -> tuple[float, str]:
    """The trim-to-trim refinement of the transition (the service's command)."""
    from service.schemas.refinements import RefineRequest
    from service.usecases.refinement import run as run_refine

    body = {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "fluid": "viscous",
        "start": {"position": [0.0, 0.0, 10.0]},
        "goal": {"position": [100.0, 40.0, 15.0]},
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 1.0},
        "refine": {"intervals": 60, "horizon_s": round(duration_s, 3), "trim_rpm": 1250},
    }
    t0 = time.perf_counter()
    out = run_refine(RefineRequest.model_validate(body))
    return time.perf_counter() - t0, out.status


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    plant = Plant(remus100_vehicle(), remus100_actuators("remus100-fins"), "viscous")
    options = LibraryOptions()
    with tempfile.TemporaryDirectory() as folder:
        cache = Path(folder)
        library_module._MEMORY.clear()
        t0 = time.perf_counter()
        library = maneuver_library(plant, options, cache_dir=cache)
        cold = time.perf_counter() - t0
        solves = len(list(cache.rglob("*.npz")))
        print(
            f"library cold: {cold:.2f} s, {solves} maneuvers solved, "
            f"{len(library.maneuvers)} kept; notes: {library.notes}"
        )
        library_module._MEMORY.clear()
        t0 = time.perf_counter()
        maneuver_library(plant, options, cache_dir=cache)
        print(f"library from disk: {time.perf_counter() - t0:.2f} s")

        goal = pose(100.0, 40.0, 15.0, 0.0)
        # a warm service: the closed loop's compiled right-hand side is built from a
        # plant's third flight and the compiled flights' kernels are numba-cached, as the
        # service's warm-up at start does (tracking.kernels.warm_up)
        from tracking.kernels import warm_up

        warm_up()
        for _ in range(3):
            plan_physical(plant, START, pose(60.0, 15.0, 10.0, 0.0))
        times, searches, plan = [], [], None
        for _ in range(max(1, args.repeats)):
            t0 = time.perf_counter()
            plan = plan_physical(plant, START, goal)
            times.append(time.perf_counter() - t0)
            searches.append(plan.timings_s["search"])
        assert plan is not None
        planned = statistics.median(times)
        print(
            f"plan 100 m / 40 m aside / 5 m deeper: {planned:.3f} s (median of {len(times)}), "
            f"{plan.status}, {plan.word}, {plan.total_duration_s:.1f} s long; its word search "
            f"{statistics.median(searches):.3f} s"
        )
        refined, status = refinement_seconds(plan.total_duration_s)
        ratio = refined / planned
        print(f"trim-to-trim refinement of the same transition: {refined:.2f} s ({status})")
        print(
            f"ratio refinement / plan: {ratio:.1f} (target >= {TARGET_RATIO:g}): "
            f"{'met' if ratio >= TARGET_RATIO else 'NOT met'}"
        )
        for goal_spec in (
            (60, 15, 10, 0),
            (30, 0, 10, 180),
            (10, 10, 10, 180),
            (-40, 20, 10, -90),
            (200, 50, 10, 0),
        ):
            t0 = time.perf_counter()
            p = plan_physical(plant, START, pose(*goal_spec))
            print(
                f"  goal {goal_spec}: {time.perf_counter() - t0:.3f} s, {p.status}, "
                f"{p.word}, {p.total_duration_s:.1f} s"
            )
        survey_seconds(plant)


def survey_seconds(plant: Plant) -> None:
    from missions.physical_survey import plan_physical_survey
    from missions.survey import SurveyArea

    for lanes, length in ((10, 1000.0), (100, 10_000.0)):
        area = SurveyArea((0.0, 0.0, 10.0), 0.0, length, 30.0 * (lanes - 1), 30.0)
        t0 = time.perf_counter()
        survey = plan_physical_survey(plant, area)
        elapsed = time.perf_counter() - t0
        flown = sum(1 for leg in survey.legs if leg.plan.planned)
        print(
            f"survey {lanes} lanes of {length:g} m: {elapsed:.2f} s, {flown} of "
            f"{len(survey.legs)} legs planned and flown ({survey.notes[0].split('; ')[-1]})"
            + (
                ""
                if lanes < 100
                else f" (target under 10 s: {'met' if elapsed < 10 else 'NOT met'})"
            )
        )


if __name__ == "__main__":
    main()
