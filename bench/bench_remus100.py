"""Benchmark: warm refinement of the 30 m turn-around on the physical REMUS 100 against
the reduced model's, in the same run (issue 12, item 8; target ratio <= 1.5).

- reduced: the paper's REMUS 100 with surge and rudder thrust (T1, T5; 20 N, 10 N),
  rest to rest between lanes 30 m apart in 60 s (``tests/reference``'s turn-around);
- physical: ``remus100`` with ``remus100-fins`` (propeller in rpm, rudder and stern
  planes within +-20 deg), from the straight-run trim heading north at 1500 rpm to
  the trim heading south 30 m east, in 40 s, flown forward (shaft-energy objective).

Each is solved cold once at N = 100 (IPOPT), then re-solved warm from its own optimum
with the goal moved 0.5 m north (a re-plan), on the cached NLP; the medians of the
warm solve times are compared (``solve_time_s``, interleaved).  No timed assert.

Run: ``.venv/bin/python bench/bench_remus100.py [--repeats R] [--intervals N]``.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace

import numpy as np

from models.actuators import torpedo_inputs
from models.dynamics import DynamicsModel, rest_state
from models.physical_actuators import RPM_PER_RAD_S
from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import euler_zyx_to_rotation, rotation_to_quaternion
from models.trim import straight_run_trim, turned
from models.vehicle import remus100_paper
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, RefinementProblem

TARGET_RATIO = 1.5


def reduced_turnaround() -> RefinementProblem:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    reversed_ = rotation_to_quaternion(euler_zyx_to_rotation(0.0, 0.0, np.pi))
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], [1.0, 0.0, 0.0, 0.0]),
        rest_state([0.0, 30.0, 10.0], reversed_),
        Horizon.fixed(60.0),
    )


def physical_turnaround() -> RefinementProblem:
    vehicle = remus100_vehicle()
    actuators = remus100_actuators("remus100-fins", vehicle)
    trim = straight_run_trim(DynamicsModel(vehicle, actuators), 1500 / RPM_PER_RAD_S)
    start = turned(trim, np.array([0.0, 0.0, 10.0]), 0.0)
    goal = turned(trim, np.array([0.0, 30.0, 10.0]), np.pi)
    return RefinementProblem(Plant(vehicle, actuators), start, goal, Horizon.fixed(40.0))


def moved(problem: RefinementProblem, shift_m: float) -> RefinementProblem:
    goal = problem.goal.copy()
    goal[0] += shift_m
    return replace(problem, goal=goal)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--intervals", type=int, default=100)
    args = parser.parse_args()
    options = RefineOptions(intervals=args.intervals)
    cases = {"reduced": reduced_turnaround(), "physical": physical_turnaround()}
    colds = {}
    for name, problem in cases.items():
        cold = refine(problem, options)
        colds[name] = cold
        print(
            f"{name:9s} cold: {cold.status} it {cold.iterations} build {cold.build_time_s:.2f} s "
            f"solve {cold.solve_time_s:.3f} s objective {cold.objective:.4g}"
        )
    # the same warm options for both: IPOPT's default barrier start, and 1e-3 (a re-plan
    # starts near an optimum; docs/ocp.md)
    for label, warm_options in (
        ("default mu_init", options),
        ("mu_init 1e-3", replace(options, mu_init=1e-3)),
    ):
        times: dict[str, list[float]] = {name: [] for name in cases}
        iterations: dict[str, list[int]] = {name: [] for name in cases}
        for name, problem in cases.items():  # builds the solver of these options, untimed
            refine(moved(problem, 0.5), warm_options, warm_start=colds[name].dense)
        for _ in range(args.repeats):
            for name, problem in cases.items():  # interleaved: the noise hits both
                warm = refine(moved(problem, 0.5), warm_options, warm_start=colds[name].dense)
                times[name].append(warm.solve_time_s)
                iterations[name].append(warm.iterations)
                if warm.status != "solved":
                    print(f"  {name} warm: {warm.status}")
        medians = {name: statistics.median(values) for name, values in times.items()}
        for name in cases:
            print(
                f"{name:9s} warm, {label} (goal +0.5 m): median solve {medians[name]:.3f} s, "
                f"iterations {sorted(iterations[name])}"
            )
        ratio = medians["physical"] / medians["reduced"]
        verdict = "met" if ratio <= TARGET_RATIO else "MISSED"
        print(f"physical / reduced warm at N = {args.intervals}, {label}: {ratio:.2f} "
              f"(target <= {TARGET_RATIO}: {verdict})")  # fmt: skip


if __name__ == "__main__":
    main()
