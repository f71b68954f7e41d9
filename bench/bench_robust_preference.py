"""What the planner's preference for robust plans costs (``tracking.prefer_robust``).

A plan that the closed loop flies only nominally (a disturbed case fails or ends more
than ``FRAGILE_M`` off) gives way to the next exact plan that holds under every case.
This prints, each against ``prefer_robust=False`` in the same process (process CPU
time, medians; no timed asserts):

- the schema GeoJSON survey's turn-around (lanes 24.1137 m apart, 2.5 m/s, 0.5 rad/s),
  whose fastest plan is fragile and a robust one exists;
- the refined-survey test's turn-around (surge and rudder bounded by 20 N and 10 N,
  lanes 30 m apart), where no plan holds under the model error: every candidate is
  flown;
- the slow test's seeded random goals (20 per set, viscous surge and rudder): how many
  are robust, their total duration, and the CPU time of the 20 plans.

Run: ``.venv/bin/python bench/bench_robust_preference.py [--quick]``.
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

from models.actuators import torpedo_inputs  # noqa: E402
from models.plant import Plant  # noqa: E402
from models.se3 import euler_zyx_to_rotation, se3_from_parts  # noqa: E402
from models.vehicle import remus100_paper  # noqa: E402
from planning.planner import Limits, Plan, PlanOptions, plan_motion  # noqa: E402
from tests.service.test_refined_survey import MAX_CONTROLS, turn_ends  # noqa: E402
from tests.tracking.test_flown_plans import GOALS, random_goal  # noqa: E402
from tracking import TrackingOptions  # noqa: E402

FASTEST = TrackingOptions(prefer_robust=False)
ROBUST = TrackingOptions()


def cpu_median(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def compare(name: str, plan: Callable[[TrackingOptions], Plan], repeats: int) -> None:
    fast, robust = plan(FASTEST), plan(ROBUST)  # also warms the caches
    t_fast = cpu_median(lambda: plan(FASTEST), repeats)
    t_robust = cpu_median(lambda: plan(ROBUST), repeats)
    rf = fast.tracking_verification.robust if fast.tracking_verification else None
    rr = robust.tracking_verification.robust if robust.tracking_verification else None
    print(
        f"{name}: fastest {fast.total_duration_s:.2f} s plan (robust {rf}) in "
        f"{t_fast:.3f} s CPU; preferred {robust.total_duration_s:.2f} s plan (robust {rr}) "
        f"in {t_robust:.3f} s CPU: ratio {t_robust / t_fast:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repeat")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    vehicle = remus100_paper()
    rudder = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"), "viscous")
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [0.0, 24.1137, 10.0])
    compare(
        "GeoJSON survey turn",
        lambda o: plan_motion(rudder, start, goal, Limits(2.5, 0.5), PlanOptions(tracking=o)),
        repeats,
    )
    bounded = Plant(
        vehicle,
        torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=MAX_CONTROLS),
        "viscous",
    )
    a, b = turn_ends(0)
    compare(
        "bounded test-survey turn",
        lambda o: plan_motion(bounded, a, b, Limits(2.0, 0.5), PlanOptions(tracking=o)),
        repeats,
    )
    origin = se3_from_parts(np.eye(3), [0.0, 0.0, 20.0])
    for options in (FASTEST, ROBUST):
        rng = np.random.default_rng(2026)
        t0 = time.process_time()
        plans = [
            plan_motion(
                rudder,
                origin,
                random_goal(rng, "torpedo-surge-rudder"),
                Limits(2.0, 0.5),
                PlanOptions(tracking=options),
            )
            for _ in range(GOALS)
        ]
        cpu = time.process_time() - t0
        verified = [p.tracking_verification for p in plans]
        robust = sum(bool(v and v.robust) for v in verified)
        planned = sum(p.planned for p in plans)
        total = sum(p.total_duration_s for p in plans if p.planned)
        print(
            f"random goals, prefer_robust={options.prefer_robust}: {planned} of {GOALS} "
            f"planned, {robust} robust, total duration {total:.1f} s, {cpu:.2f} s CPU"
        )


if __name__ == "__main__":
    main()
