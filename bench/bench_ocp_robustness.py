"""How often the refinement solves random problems, and how long it takes: IPOPT as the
default has it (the monotone barrier update, then the adaptive one and then MUMPS
scaling 77 when a solve stalls or fails: ``ipopt_fallback_mu_strategy``,
``ipopt_fallback_scaling``), as it was until 2026-12-17 (adaptive, then scaling 77),
monotone alone, the adaptive update with either MUMPS scaling of its KKT matrix
(``RefineOptions.ipopt_mumps_scaling``) alone, and FATROP.

Each seed draws problems from the REMUS 100 in the paper's fluid or with C_G 2 cm below
C_B, cycling through three actuator sets (surge and rudder, 20 N and 10 N; surge,
pitch and yaw torques, 20 N and 10 N m; all six coordinate inputs, 20 each), rest to
rest from 10 m depth, level and heading north, to a goal up to 20 m away north and east,
up to 5 m deeper or shallower (not for surge and rudder, which cannot change depth),
at a uniformly drawn heading, in a fixed horizon of 30 to 60 s; 40 % of them inside a
depth band 2 m beyond both ends, 30 % in a horizontal current of up to 0.2 m/s per axis.
Energy objective, Radau d = 3, N = 50 (the library's default), a cold start, a CPU limit
of 20 s per solve (IPOPT; FATROP has no time limit, 500 iterations bound it).  All
configurations solve the same problems in the same process.

Printed per problem: status, iterations, solve time and objective for each
configuration (they can end in different local optima of this non-convex problem);
then the solved counts, the total times, and the time of the default IPOPT against
FATROP summed over the problems both solve.  No thresholds: the figures are the result.

Run: ``.venv/bin/python bench/bench_ocp_robustness.py [--seeds 1 2] [--count 18]
[--intervals 50] [--solvers ipopt ipopt-0 ipopt-77 fatrop]``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from models.actuators import coordinate_inputs, torpedo_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, rotation_to_quaternion
from models.vehicle import remus100_paper, remus100_righting
from ocp.driver import refine
from ocp.options import MuStrategy, RefineOptions, SolverName
from ocp.problem import Horizon, PathLimits, RefinementProblem

INTERVALS = 50  # the library's default; --intervals changes it


def _options(
    solver: SolverName = "ipopt",
    scaling: int = 0,
    fallback: int | None = None,
    mu: MuStrategy = "monotone",
    fallback_mu: MuStrategy | None = None,
) -> RefineOptions:
    return RefineOptions(
        intervals=INTERVALS,
        solver=solver,
        verify=False,
        max_cpu_s=20.0,
        max_iterations=500,
        ipopt_mumps_scaling=scaling,
        ipopt_fallback_scaling=fallback,
        ipopt_mu_strategy=mu,
        ipopt_fallback_mu_strategy=fallback_mu,
    )


CONFIGURATIONS = {
    "ipopt": _options("ipopt", 0, fallback=77, fallback_mu="adaptive"),
    "ipopt-adaptive": _options("ipopt", 0, fallback=77, mu="adaptive"),
    "ipopt-monotone": _options("ipopt", 0),
    "ipopt-0": _options("ipopt", 0, mu="adaptive"),
    "ipopt-77": _options("ipopt", 77, mu="adaptive"),
    "fatrop": _options("fatrop"),
}
LABELS = {
    "ipopt": "IPOPT, monotone, fallbacks adaptive then 77 (default)",
    "ipopt-adaptive": "IPOPT, adaptive, fallback 77 (until 2026-12-17)",
    "ipopt-monotone": "IPOPT, scaling 0, monotone barrier only",
    "ipopt-0": "IPOPT, adaptive, MUMPS scaling none (0) only",
    "ipopt-77": "IPOPT, adaptive, MUMPS scaling automatic (77) only",
    "fatrop": "FATROP",
}


def random_problems(seed: int, count: int) -> list[RefinementProblem]:
    rng = np.random.default_rng(seed)
    level = rotation_to_quaternion(np.eye(3))
    problems = []
    for i in range(count):
        vehicle = remus100_righting() if rng.random() < 0.5 else remus100_paper()
        kind = i % 3
        if kind == 0:
            actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
            dz = 0.0
        elif kind == 1:
            actuators = coordinate_inputs(vehicle, [1, 5, 6], max_controls=[20.0, 10.0, 10.0])
            dz = float(rng.uniform(-5.0, 5.0))
        else:
            actuators = coordinate_inputs(vehicle, [1, 2, 3, 4, 5, 6], max_controls=[20.0] * 6)
            dz = float(rng.uniform(-5.0, 5.0))
        heading = float(rng.uniform(-np.pi, np.pi))
        goal = rest_state(
            [rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0), 10.0 + dz],
            rotation_to_quaternion(euler_zyx_to_rotation(0.0, 0.0, heading)),
        )
        banded = rng.random() < 0.4
        limits = (
            PathLimits(depth_band_m=(min(10.0, 10.0 + dz) - 2.0, max(10.0, 10.0 + dz) + 2.0))
            if banded
            else PathLimits()
        )
        current = (
            np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0])
            if rng.random() < 0.3
            else np.zeros(3)
        )
        problems.append(
            RefinementProblem(
                Plant(vehicle, actuators, current_ned=current),
                rest_state([0.0, 0.0, 10.0], level),
                goal,
                Horizon.fixed(float(rng.uniform(30.0, 60.0))),
                limits=limits,
            )
        )
    return problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--count", type=int, default=18)
    parser.add_argument("--intervals", type=int, default=INTERVALS)
    parser.add_argument(
        "--solvers", nargs="+", choices=list(CONFIGURATIONS), default=list(CONFIGURATIONS)
    )
    args = parser.parse_args()
    configurations = {
        label: replace(CONFIGURATIONS[label], intervals=args.intervals) for label in args.solvers
    }
    solved = dict.fromkeys(configurations, 0)
    seconds = dict.fromkeys(configurations, 0.0)
    labels = list(configurations)
    both = [0.0, 0.0]  # default IPOPT, FATROP: time on the problems both solve
    total = 0
    print(f"Random refinement problems, N = {args.intervals}, cold start; per configuration:")
    for label in labels:
        print(f"  {LABELS[label]}: status, iterations, solve time, objective")
    for seed in args.seeds:
        for k, problem in enumerate(random_problems(seed, args.count)):
            total += 1
            cells = []
            results = {}
            for label, configuration in configurations.items():
                r = results[label] = refine(problem, configuration)
                solved[label] += r.status == "solved"
                seconds[label] += r.solve_time_s
                cells.append(
                    f"{r.status:<15} {r.iterations:4d} it {r.solve_time_s:6.2f} s "
                    f"J {r.objective:9.5g}"
                )
            banded = problem.limits.depth_band_m is not None
            print(
                f"seed {seed} #{k:2d} m={problem.actuators.size} band={banded!s:<5} "
                f"current={bool(np.any(problem.current_ned))!s:<5} | " + " | ".join(cells),
                flush=True,
            )
            ipopt, fatrop = results.get("ipopt"), results.get("fatrop")
            if ipopt and fatrop and ipopt.status == fatrop.status == "solved":
                both[0] += ipopt.solve_time_s
                both[1] += fatrop.solve_time_s
    print()
    for label in labels:
        print(
            f"{LABELS[label]:<40} solved {solved[label]:3d} of {total}, "
            f"total solve time {seconds[label]:7.1f} s"
        )
    if {"ipopt", "fatrop"} <= set(labels):
        print(
            f"where the default IPOPT and FATROP both solve: {both[0]:.1f} s against "
            f"{both[1]:.1f} s, ratio {both[0] / both[1]:.2f}"
            if both[1] > 0
            else "no problem solved by both the default IPOPT and FATROP"
        )


if __name__ == "__main__":
    main()
