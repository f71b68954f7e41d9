"""What the uncertainty box costs and what it buys (issue 33).

Part 1, the cost per plan, against today's verification in the same process (process
CPU time, medians; no timed asserts): the schema's straight plan and a rudder turn,
verified (a) as before the box (nominal, model error, offset), (b) with the box's
corners and centre, (c) with the margin searched as well; and the whole plan
(``plan_motion``) with and without the box.

Part 2, margins per actuator set over seeded random goals (positions within 40 m, any
heading, planar for the rudder set; ``tests/tracking/test_flown_plans.random_goal``):
"before", the plan the planner chose without the box (robust meaning the old cases
within 1 m), its margin searched afterwards; "after", the plan chosen for the box.
For each: how many are robust for the default box, the least and median margin, and
the CPU time of all the plans.

Run: ``.venv/bin/python bench/bench_uncertainty_box.py [--goals N] [--sets ...]``.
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

from models.actuators import coordinate_inputs, torpedo_inputs  # noqa: E402
from models.plant import Plant  # noqa: E402
from models.se3 import euler_zyx_to_rotation, se3_from_parts  # noqa: E402
from models.vehicle import remus100_paper  # noqa: E402
from planning.planner import Limits, Plan, PlanOptions, plan_motion  # noqa: E402
from tests.tracking.test_flown_plans import random_goal  # noqa: E402
from tracking import TrackingOptions, VerificationOptions, verify_tracking  # noqa: E402
from tracking.flight_integrator import compile_flights  # noqa: E402

START = se3_from_parts(np.eye(3), [0.0, 0.0, 20.0])
LIMITS = Limits(2.0, 0.5)
BEFORE = TrackingOptions(verification=VerificationOptions(uncertainty=None))
SETS = ("coordinates", "torpedo-surge-pitch-yaw", "torpedo-surge-rudder")


def plant_of(name: str) -> Plant:
    vehicle = remus100_paper()
    if name == "coordinates":
        actuators = coordinate_inputs(vehicle, (1, 2, 3, 4, 5, 6))
    else:
        actuators = torpedo_inputs(vehicle, name)  # type: ignore[arg-type]
    plant = Plant(vehicle, actuators, "viscous")
    compile_flights([plant.dynamics], perturbed=True)  # what a warm service process has
    return plant


def cpu_median(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def part1(repeats: int) -> None:
    print("part 1: the cost per plan (CPU ms, median)")
    plant = plant_of("torpedo-surge-rudder")
    goals = {
        "straight 20 m": se3_from_parts(np.eye(3), [20.0, 0.0, 20.0]),
        "turn 90 deg": se3_from_parts(euler_zyx_to_rotation(0, 0, np.pi / 2), [15.0, 10.0, 20.0]),
    }
    variants = {
        "before (3 cases)": VerificationOptions(uncertainty=None),
        "box cases": VerificationOptions(margin=False),
        "box + margin": VerificationOptions(),
    }
    for name, goal in goals.items():
        plan = plan_motion(plant, START, goal, Limits(2.0, 0.5), PlanOptions(tracking=BEFORE))
        assert plan.tracking is not None
        base = None
        for label, opts in variants.items():
            tv = verify_tracking(plant, plan.tracking, plan.goal_pose, opts)
            ctl, end = plan.tracking, plan.goal_pose
            t = cpu_median(lambda o=opts, c=ctl, g=end: verify_tracking(plant, c, g, o), repeats)
            base = base or t
            flights = len(tv.cases) + (tv.margin.flights if tv.margin else 0)
            margin = "" if tv.margin is None else f", margin {tv.margin.fraction:.2f}"
            print(
                f"  {name}, verification {label}: {1e3 * t:.1f} ms, {flights} flights "
                f"({t / base:.2f} of before){margin}"
            )
        for label, tracking in (("before", BEFORE), ("with the box", TrackingOptions())):
            opts = PlanOptions(tracking=tracking)
            t = cpu_median(lambda o=opts, g=goal: plan_motion(plant, START, g, LIMITS, o), repeats)
            print(f"  {name}, whole plan {label}: {1e3 * t:.1f} ms")


def margin_of(plant: Plant, plan: Plan) -> tuple[bool, float]:
    tv = plan.tracking_verification
    if not plan.planned or tv is None or plan.tracking is None:
        return False, 0.0
    if tv.margin is None:  # the "before" plan: its box and margin flown afterwards
        tv = verify_tracking(plant, plan.tracking, plan.goal_pose)
    return bool(tv.robust), (tv.margin.fraction if tv.margin else 0.0)


def part2(goals: int, sets: list[str]) -> None:
    print(f"part 2: margins over {goals} seeded random goals a set (Limits(2.0, 0.5))")
    for name in sets:
        plant = plant_of(name)
        for label, tracking in (("before", BEFORE), ("after", TrackingOptions())):
            rng = np.random.default_rng(2026)
            robust, margins, cpu = 0, [], 0.0
            for _ in range(goals):
                goal = random_goal(rng, name if name != "coordinates" else (1,))
                t0 = time.process_time()
                plan = plan_motion(
                    plant, START, goal, Limits(2.0, 0.5), PlanOptions(tracking=tracking)
                )
                cpu += time.process_time() - t0
                ok, fraction = margin_of(plant, plan)
                robust += ok
                margins.append(fraction)
            print(
                f"  {name} {label}: robust {robust}/{goals}, margin least {min(margins):.2f}, "
                f"median {statistics.median(margins):.2f}; {cpu:.1f} s CPU for the plans "
                f"({1e3 * cpu / goals:.0f} ms a plan)",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--goals", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--sets", nargs="*", default=list(SETS))
    parser.add_argument("--part", type=int, choices=(1, 2))
    args = parser.parse_args()
    if args.part in (None, 1):
        part1(args.repeats)
    if args.part in (None, 2):
        part2(args.goals, args.sets)


if __name__ == "__main__":
    main()
