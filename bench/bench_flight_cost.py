"""What the closed-loop verification's CVODES flights cost, and where the cost comes
from (issue 11's HTTP target: 100 distinct straight plans/s on 2 cores, about 20 ms
of CPU a plan with HTTP included).  Ratios against a baseline in the same process; no
timed asserts.

1. The verification flights of the straight plan of ``bench/bench_http.py`` (three
   cases stacked, about 200 intervals) at CVODES tolerances from 1e-11 to 1e-3: the time of
   each against the default (rtol 1e-8), and how far its positions are from the
   flights at 1e-11.  The cheapest row is the floor of casadi's integrator over that
   grid, whatever the accuracy.
2. Why the grid costs steps, on a toy (a harmonic oscillator, 10 s, 200 intervals):
   casadi's integrator with a piecewise-constant input does not re-initialise CVODES
   where the input changes; it stops there (``CVodeSetStopTime``) and goes on with its
   history.  The steps with no input change, with a stop but no change of the
   right-hand side, with a jump of 1e-6 in it at every interval, and with CVODES
   re-initialised at every interval (one integrator call an interval).

Run: ``.venv/bin/python bench/bench_flight_cost.py [--repeats 10]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import tracking.verification as verification  # noqa: E402
from bench.bench_http import distinct, plan_body  # noqa: E402
from service.tasks import run_plan_task  # noqa: E402
from tracking.closed_loop import simulate_flights  # noqa: E402

TOLERANCES = (1e-11, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-3)
DEFAULT_RTOL = 1e-8


def captured_flights() -> tuple[Any, list[Any]]:
    """The controller and the flights the verification of one straight plan flies."""
    seen: dict[str, Any] = {}
    flown = verification.simulate_flights

    def capture(controller: Any, flights: Any, **options: Any) -> Any:
        seen["controller"], seen["flights"] = controller, list(flights)
        return flown(controller, flights, **options)

    verification.simulate_flights = capture  # type: ignore[assignment]
    try:
        run_plan_task(distinct(plan_body("straight"), 7))
    finally:
        verification.simulate_flights = flown  # type: ignore[assignment]
    return seen["controller"], seen["flights"]


def part1(repeats: int) -> None:
    controller, flights = captured_flights()
    print(
        f"1. straight plan: {len(flights)} cases stacked, "
        f"{len(controller.reference.t_s) - 1} intervals"
    )
    times: dict[float, float] = {}
    positions: dict[float, np.ndarray] = {}
    for rtol in TOLERANCES:
        simulate_flights(controller, flights, rtol=rtol, atol=rtol)  # builds the integrator
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            runs = simulate_flights(controller, flights, rtol=rtol, atol=rtol)
            best = min(best, time.perf_counter() - t0)
        times[rtol] = best
        positions[rtol] = np.array([run.states[:, 0:3] for run in runs])
    truth = positions[TOLERANCES[0]]
    for rtol in TOLERANCES:
        off = float(np.max(np.abs(positions[rtol] - truth)))
        print(
            f"   rtol {rtol:7.0e}: {1000 * times[rtol]:6.2f} ms "
            f"(ratio {times[rtol] / times[DEFAULT_RTOL]:4.2f} to rtol {DEFAULT_RTOL:g}), "
            f"positions {off:.1e} m from rtol {TOLERANCES[0]:g}"
        )


def _toy_steps(ode: ca.SX, x: ca.SX, u: ca.SX, jumps: np.ndarray, reinit: bool) -> int:
    options = {
        "abstol": 1e-9,
        "reltol": 1e-9,
        "linear_multistep_method": "adams",
        "nonlinear_solver_iteration": "functional",
    }
    dae = {"x": x, "u": u, "ode": ode}
    n = len(jumps)
    if not reinit:
        grid = list(np.linspace(0.0, 10.0, n + 1)[1:])
        F = ca.integrator("toy", "cvodes", dae, 0.0, grid, options)
        F(x0=[1.0, 0.0], u=jumps[None, :])
        return int(F.stats()["nsteps"])
    F = ca.integrator("toy", "cvodes", dae, 0.0, 10.0 / n, options)
    state, steps = np.array([1.0, 0.0]), 0
    for k in range(n):
        state = np.asarray(F(x0=state, u=jumps[k])["xf"]).ravel()
        steps += int(F.stats()["nsteps"])
    return steps


def part2() -> None:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    forced = ca.vertcat(x[1], -x[0] + u)
    unforced = ca.vertcat(x[1], -x[0] + 0.0 * u)  # the input changes, the ode does not
    n = 200
    flips = 1e-6 * (np.arange(n) % 2)
    still = np.zeros(n)
    rows = [
        ("no input change (no stop)", _toy_steps(forced, x, u, still, False)),
        ("a stop at every interval, ode unchanged", _toy_steps(unforced, x, u, flips, False)),
        ("a jump of 1e-6 in the ode at every interval", _toy_steps(forced, x, u, flips, False)),
        ("the same, CVODES re-initialised at each", _toy_steps(forced, x, u, flips, True)),
    ]
    base = rows[0][1]
    print(f"2. toy oscillator, 10 s, {n} intervals, rtol 1e-9: CVODES steps")
    for label, steps in rows:
        print(f"   {label:48s} {steps:5d} (ratio {steps / base:4.1f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    part1(args.repeats)
    part2()


if __name__ == "__main__":
    main()
