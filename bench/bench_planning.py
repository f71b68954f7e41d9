"""Benchmarks of the kinematic planner and the survey missions.

Prints medians (wall clock, s; the survey ratios in process CPU time, which other
processes on a shared machine do not inflate) and ratios; no timed asserts.  Run with
``.venv/bin/python bench/bench_planning.py`` (``--quick`` for fewer repeats).

- a plan with up to three segments (REMUS surge + rudder, viscous, a planar goal
  reached with reverse turns), with and without the simulation check, and a
  fully actuated single screw motion;
- the paper's Section 6 survey (two 10 km transects and the turn-around);
- a 100-lane survey against a 10-lane one, fully actuated REMUS in the viscous
  fluid, with congruent legs reused (the default) and with every leg planned and
  simulated afresh: the second ratio should stay near the ratio of the leg counts.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from missions.survey import SurveyArea, SurveyOptions, paper_mission, plan_survey  # noqa: E402
from models.actuators import coordinate_inputs, torpedo_inputs  # noqa: E402
from models.plant import Plant  # noqa: E402
from models.se3 import euler_zyx_to_rotation, se3_from_parts  # noqa: E402
from models.vehicle import remus100_paper  # noqa: E402
from planning.planner import Limits, plan_motion  # noqa: E402


def median_time(fn: Callable[[], object], repeats: int, clock: str = "wall") -> float:
    """Median of ``repeats`` runs, wall clock or process CPU time (s); CPU time is the
    robust one on a shared machine."""
    timer = time.perf_counter if clock == "wall" else time.process_time
    times = []
    for _ in range(repeats):
        t0 = timer()
        fn()
        times.append(timer() - t0)
    return statistics.median(times)


def pose(x: float, y: float, yaw: float) -> np.ndarray:
    return se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, yaw), [x, y, 10.0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    vehicle = remus100_paper()
    rudder = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    full = coordinate_inputs(vehicle, range(1, 7))
    limits = Limits(2.0, 0.5)
    start, goal = pose(0.0, 0.0, 0.0), pose(20.0, 10.0, np.pi)
    plan_motion(Plant(vehicle, rudder, "viscous"), start, goal, limits)  # warm caches

    def three(verify: bool) -> Callable[[], object]:
        return lambda: plan_motion(
            Plant(vehicle, rudder, "viscous"), start, goal, limits, verify=verify
        )

    plan = plan_motion(Plant(vehicle, rudder, "viscous"), start, goal, limits)
    print(f"plan, {len(plan.segments)} segments ({plan.status}):")
    search = median_time(three(False), 3 * repeats)
    search_cpu = median_time(three(False), 3 * repeats, clock="cpu")
    verified = median_time(three(True), repeats)
    print(
        f"  search + controls      median {search * 1e3:9.1f} ms   (target < 20 ms; "
        f"CPU time {search_cpu * 1e3:.1f} ms, which load on a shared machine inflates less)"
    )
    print(f"  with simulation check  median {verified * 1e3:9.1f} ms")
    screw_goal = se3_from_parts(euler_zyx_to_rotation(0.2, 0.1, 1.0), [5.0, 3.0, 12.0])
    screw = median_time(
        lambda: plan_motion(
            Plant(vehicle, full, "viscous"), start, screw_goal, limits, verify=False
        ),
        repeats,
    )
    screw_v = median_time(
        lambda: plan_motion(Plant(vehicle, full, "viscous"), start, screw_goal, limits), repeats
    )
    print(
        f"fully actuated screw     median {screw * 1e3:9.1f} ms   "
        f"(with check {screw_v * 1e3:.1f} ms)"
    )

    paper = median_time(lambda: paper_mission("viscous"), max(1, repeats // 3))
    survey = paper_mission("viscous")
    print(
        f"paper survey (viscous)   median {paper:9.2f} s    legs {len(survey.legs)}, "
        f"needs refinement {list(survey.needs_refinement)}"
    )

    def lanes(n: int, reuse: bool) -> Callable[[], object]:
        area = SurveyArea((0.0, 0.0, 5.0), 0.0, 60.0, 10.0 * (n - 1), lane_spacing_m=10.0)
        return lambda: plan_survey(
            Plant(vehicle, full, "viscous"),
            area,
            Limits(1.0, 0.3),
            SurveyOptions(reuse_congruent=reuse),
        )

    for reuse in (True, False):
        r = 1 if not reuse else max(1, repeats // 2)
        t10 = median_time(lanes(10, reuse), r, clock="cpu")
        t100 = median_time(lanes(100, reuse), r, clock="cpu")
        label = "reusing congruent legs" if reuse else "every leg afresh     "
        print(
            f"survey {label}  CPU 10 lanes {t10:7.3f} s  100 lanes {t100:7.3f} s  "
            f"ratio {t100 / t10:5.2f}  (legs 19 -> 199: {199 / 19:.2f})  "
            f"per extra leg {(t100 - t10) / 180 * 1e3:.1f} ms"
        )


if __name__ == "__main__":
    main()
