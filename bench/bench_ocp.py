"""Benchmark of the OCP refinement on the survey turn-around (issue 4, item 8).

REMUS 100 with surge and rudder thrust (paper T1, T5; 20 N and 10 N), rest to rest
from the end of one transect (heading north) to the start of the next 10 m east
(heading south) in 40 s, energy objective, Radau degree 3, N = 50, 100, 200.

Printed from one run, no timed asserts:

* build time (transcription + solver construction), solve time and iterations,
  IPOPT (MUMPS) and FATROP, cold start (straight line, slerped attitude);
* warm against cold: the cold solution warm-starts a re-solve with the goal moved by
  0.5 m (a re-plan), on the cached NLP, with each solver's default barrier start and
  with ``RefineOptions.mu_init`` 1e-3 (both solvers, interleaved);
* cached re-solve against build-and-solve, end to end through ``ocp.refine``;
* solve-time ratio N=200 / N=100 (linear growth would be 2).

Targets of the issue on this machine: a warm solve at N = 100 under 0.25 s (median);
FATROP at least 1.5x faster than IPOPT where both solve (FATROP's solve includes the
goal-row reduction of ``CollocationNLP.dependent_goal_rows``, ~3 ms at N = 100; warm,
each solver is taken at its faster barrier start); a cached re-solve at least 5x
faster end to end than building and solving; N=200 / N=100 at most 2.5.

Run: ``.venv/bin/python bench/bench_ocp.py [--repeats R] [--intervals 50 100 200]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np

from models.actuators import torpedo_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, rotation_to_quaternion
from models.vehicle import remus100_paper
from ocp.cache import clear_cache
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, RefinementProblem
from ocp.solution import RefinementResult

SOLVERS = ("ipopt", "fatrop")
REPLAN_MU_INIT = 1e-3  # RefineOptions.mu_init of the warm re-solve's second variant


def turnaround(lane_spacing_m: float = 10.0) -> RefinementProblem:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], rotation_to_quaternion(np.eye(3))),
        rest_state(
            [0.0, lane_spacing_m, 10.0],
            rotation_to_quaternion(euler_zyx_to_rotation(0.0, 0.0, np.pi)),
        ),
        Horizon.fixed(40.0),
    )


def moved_goal(problem: RefinementProblem, shift_m: float) -> RefinementProblem:
    goal = problem.goal.copy()
    goal[0] += shift_m
    return replace(problem, goal=goal)


def line(label: str, r: RefinementResult, wall_s: float | None = None) -> str:
    extra = "" if wall_s is None else f"  end-to-end {wall_s:7.3f} s"
    return (
        f"  {label:<40} {r.status:<16} it {r.iterations:4d}  build {r.build_time_s:6.3f} s  "
        f"solve {r.solve_time_s:6.3f} s  J {r.objective:9.5f}  "
        f"resim {r.final_position_error_m:8.1e} m{extra}"
    )


def ratio(a: float, b: float) -> str:
    return f"{a / b:6.2f}" if b > 0 and np.isfinite(a / b) else "   n/a"


def cold_solves(
    problem: RefinementProblem, n: int, args: argparse.Namespace
) -> tuple[dict[str, float], dict[str, RefinementResult], dict[str, RefineOptions]]:
    """Each solver's build-and-solve from the straight line, then its cached cold
    re-solves: the row of figures, the cold results and each solver's options."""
    row: dict[str, float] = {}
    colds: dict[str, RefinementResult] = {}
    options: dict[str, RefineOptions] = {}
    for solver in SOLVERS:
        options[solver] = RefineOptions(
            intervals=n,
            solver=solver,  # type: ignore[arg-type]
            max_iterations=args.fatrop_iterations if solver == "fatrop" else 500,
            verify=False,  # timed separately: the re-simulation is not the solve
        )
        clear_cache()
        start = time.perf_counter()
        cold = refine(problem, options[solver])
        build_and_solve = time.perf_counter() - start
        if solver == "ipopt":
            start = time.perf_counter()
            checked = refine(problem, replace(options[solver], verify=True))
            print(line("ipopt cold, re-simulated", checked, time.perf_counter() - start))
        print(line(f"{solver} cold (build+solve)", cold, build_and_solve))
        cold_times = [cold.solve_time_s]
        for _ in range(args.repeats):
            cold_times.append(refine(problem, options[solver]).solve_time_s)  # cached
        row[f"{solver}_build"] = cold.build_time_s
        row[f"{solver}_cold"] = statistics.median(cold_times)
        row[f"{solver}_build_and_solve"] = build_and_solve
        row[f"{solver}_solved"] = float(cold.status == "solved")
        colds[solver] = cold
    return row, colds, options


def warm_solves(
    moved: RefinementProblem,
    options: dict[str, RefineOptions],
    colds: dict[str, RefinementResult],
    row: dict[str, float],
    repeats: int,
) -> None:
    """Warm re-solves into ``row``, both solvers interleaved so that a change of the
    machine's load falls on both; with the default barrier start and with mu_init 1e-3
    (the re-plan setting).  An unconverged point is no warm start worth timing."""
    # (solver, key of its figures) -> options: "ipopt" and "ipopt_mu" for IPOPT, ...
    warm_options = {
        (solver, solver + suffix): replace(options[solver], **extra)
        for solver in SOLVERS
        if colds[solver].status == "solved"
        for suffix, extra in (("", {}), ("_mu", {"mu_init": REPLAN_MU_INIT}))
    }
    warm_runs: dict[str, list[tuple[float, RefinementResult]]] = {}
    for (solver, key), opts in warm_options.items():
        refine(moved, opts, warm_start=colds[solver].dense)  # builds its solver, untimed
        warm_runs[key] = []
    for _ in range(repeats):
        for (solver, key), opts in warm_options.items():
            start = time.perf_counter()
            warm = refine(moved, opts, warm_start=colds[solver].dense)
            warm_runs[key].append((time.perf_counter() - start, warm))
    for (solver, key), _opts in warm_options.items():
        runs = warm_runs[key]
        label = f"{solver} warm, goal +0.5 m" + (
            f", mu_init {REPLAN_MU_INIT:g}" if key.endswith("_mu") else ""
        )
        print(line(label, runs[-1][1], statistics.median(w for w, _ in runs)))
        row[f"{key}_warm"] = statistics.median(r.solve_time_s for _, r in runs)
        row[f"{key}_cached"] = statistics.median(w for w, _ in runs)
        if any(r.status != "solved" for _, r in runs):
            row[f"{solver}_solved"] = 0.0


def print_ratios(row: dict[str, float]) -> None:
    """One N's medians and ratios: IPOPT against FATROP, cold against warm, building
    against a cached re-solve."""
    nan = float("nan")
    warm_ipopt = min(row.get("ipopt_warm", nan), row.get("ipopt_mu_warm", nan))
    warm_fatrop = min(row.get("fatrop_warm", nan), row.get("fatrop_mu_warm", nan))
    print(
        f"  medians: IPOPT cold {row['ipopt_cold']:.3f} s, warm "
        f"{row.get('ipopt_warm', nan):.3f} s "
        f"({row.get('ipopt_mu_warm', nan):.3f} s at mu_init {REPLAN_MU_INIT:g}); FATROP "
        f"cold {row['fatrop_cold']:.3f} s, warm {row.get('fatrop_warm', nan):.3f} s "
        f"({row.get('fatrop_mu_warm', nan):.3f} s)"
    )
    both = row["ipopt_solved"] and row["fatrop_solved"]
    print(
        f"  ratios IPOPT/FATROP: cold {ratio(row['ipopt_cold'], row['fatrop_cold'])}, "
        f"warm {ratio(row.get('ipopt_warm', nan), row.get('fatrop_warm', nan))} "
        f"(default barrier start), "
        f"{ratio(row.get('ipopt_mu_warm', nan), row.get('fatrop_mu_warm', nan))} "
        f"(both at mu_init {REPLAN_MU_INIT:g}), {ratio(warm_ipopt, warm_fatrop)} "
        f"(each at its faster start)"
        f"{'' if both else ' (FATROP did not solve: not comparable)'}"
    )
    print(
        f"  cold/warm IPOPT {ratio(row['ipopt_cold'], row.get('ipopt_warm', nan))};  "
        f"build+solve / cached re-solve IPOPT "
        f"{ratio(row['ipopt_build_and_solve'], row.get('ipopt_cached', nan))}, FATROP "
        f"{ratio(row['fatrop_build_and_solve'], row.get('fatrop_cached', nan))}"
    )


def print_scaling(summary: dict[int, dict[str, float]]) -> None:
    """How the solve grows from N = 100 to 200, and the warm solve against its target."""
    if 100 in summary and 200 in summary:
        a, b = summary[200], summary[100]
        print(
            f"\nN=200 / N=100: IPOPT cold solve {ratio(a['ipopt_cold'], b['ipopt_cold'])}, "
            f"warm solve {ratio(a['ipopt_warm'], b['ipopt_warm'])}, "
            f"build {ratio(a['ipopt_build'], b['ipopt_build'])}"
        )
    if 100 in summary:
        warm_s = summary[100]["ipopt_warm"]
        print(f"warm IPOPT solve at N = 100: {warm_s:.3f} s median (target 0.25 s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--intervals", type=int, nargs="+", default=[50, 100, 200])
    parser.add_argument("--fatrop-iterations", type=int, default=300)
    args = parser.parse_args()
    problem = turnaround()
    moved = moved_goal(problem, 0.5)
    summary: dict[int, dict[str, float]] = {}
    print("OCP refinement benchmark: REMUS turn-around, lanes 10 m, T = 40 s, Radau d = 3")
    for n in args.intervals:
        print(f"\nN = {n}")
        row, colds, options = cold_solves(problem, n, args)
        warm_solves(moved, options, colds, row, args.repeats)
        summary[n] = row
        print_ratios(row)
    print_scaling(summary)


if __name__ == "__main__":
    main()
