"""The compiled closed-loop flights (``tracking/flight_integrator.py``) against CVODES,
and a distinct straight plan in process with each (issue 31).  Ratios against the
CVODES path run in the same process; absolute figures printed beside them; no timed
asserts.

1. Flights: the verification's cases of the straight plan of ``bench/bench_http.py``
   (nominal, model error, offset) and of the schema's 3-segment plan, flown by the
   compiled integrator (its default rtol, each case alone, one call) and by CVODES as
   the verification flies it (stacked, rtol 1e-8, on the compiled right-hand side):
   least CPU time of ``--repeats``, steps, and each one's largest distance (m) from an
   independent DOP853 flight (rtol 1e-10) of the numpy law
   (``tests/tracking/test_flight_integrator.py``).
2. A distinct straight plan in process (``service.tasks.run_plan_task``: search,
   sampling, design, all its closed-loop cases, the answer's JSON-ready result), CPU
   time (``time.process_time``) per plan, median of ``--plans`` plans, the compiled
   flights against today's CVODES path (the compiled integrator made unavailable).
   Target: under 12 ms of CPU.
3. The 6250 s transect of the paper's survey designed and flown (all cases), as planned
   and resampled every 0.075 s: the peak of traced allocations (tracemalloc) of the
   design and of the flights, compiled and CVODES, and the peak RSS each adds (each in
   a process of its own).  Target: under 150 MB.

Run: ``.venv/bin/python bench/bench_compiled_flights.py [--repeats 10] [--plans 40]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import tracking.flight_integrator as flight_integrator  # noqa: E402
import tracking.verification as verification  # noqa: E402
from bench.bench_http import distinct, plan_body  # noqa: E402
from service.tasks import run_plan_task  # noqa: E402
from tests.tracking.test_flight_integrator import dop853_flight  # noqa: E402
from tracking.closed_loop import compile_right_hand_side, simulate_flights  # noqa: E402

TARGET_PLAN_CPU_MS = 12.0
CVODES_RTOL = verification.VerificationOptions().rtol
COMPILED_RTOL = verification.VerificationOptions().compiled_rtol


def _unavailable(*args: Any, **kwargs: Any) -> None:
    """``fly_compiled`` where nothing is compiled: the verification flies CVODES."""
    return None


def captured(body: dict[str, Any]) -> tuple[Any, list[Any]]:
    """The (settled) controller and the flights the verification of ``body`` flies."""
    seen: dict[str, Any] = {}
    flown = verification.simulate_flights
    compiled = flight_integrator.fly_compiled

    def capture(controller: Any, flights: Any, **options: Any) -> Any:
        seen["controller"], seen["flights"] = controller, list(flights)
        return flown(controller, flights, **options)

    setattr(verification, "simulate_flights", capture)  # noqa: B010 - a patch, not typed
    setattr(flight_integrator, "fly_compiled", _unavailable)  # noqa: B010
    try:
        run_plan_task(body)
    finally:
        setattr(verification, "simulate_flights", flown)  # noqa: B010
        setattr(flight_integrator, "fly_compiled", compiled)  # noqa: B010
    return seen["controller"], seen["flights"]


def best_of(repeats: int, run: Any) -> tuple[float, Any]:
    """The least CPU time (s) of ``repeats`` calls (CPU, not wall: the machine's two
    cores are shared, and a wall clock measures the neighbours too) and the result."""
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.process_time()
        out = run()
        best = min(best, time.process_time() - t0)
    return best, out


def flights_row(label: str, body: dict[str, Any], repeats: int) -> None:
    controller, flights = captured(body)
    models = tuple(f.model for f in flights)
    assert compile_right_hand_side(models)  # CVODES on its compiled right-hand side
    assert flight_integrator.compile_flights(models)

    def cvodes() -> Any:
        return simulate_flights(controller, flights, rtol=CVODES_RTOL, atol=CVODES_RTOL)

    def compiled() -> Any:
        return flight_integrator.fly_compiled(controller, flights)

    cvodes()  # builds the integrator (on the compiled right-hand side)
    compiled()
    t_cv, cv = best_of(repeats, cvodes)
    t_c, co = best_of(repeats, compiled)
    steps = flight_integrator.flight_steps(controller, flights)
    truth = [dop853_flight(controller, f) for f in flights]

    def gap(runs: Any) -> str:
        far = [
            np.linalg.norm(r.states[:, :3] - d[:, :3], axis=1).max()
            for r, d in zip(runs, truth, strict=True)
        ]
        return ", ".join(f"{v:.1e}" for v in far)

    m = flights[0].model.actuators.size
    intervals = len(flight_integrator.flight_grid(controller, m)[0]) - 1
    print(f"   {label}: {len(flights)} cases, {intervals} hold intervals")
    print(f"     CVODES rtol {CVODES_RTOL:g}: {1e3 * t_cv:6.2f} ms CPU; from DOP853 (m): {gap(cv)}")
    print(
        f"     compiled rtol {COMPILED_RTOL:g}: {1e3 * t_c:6.2f} ms CPU "
        f"(ratio {t_c / t_cv:.2f} of CVODES); steps accepted/rejected per case "
        f"{steps.sum(axis=1).tolist()}; from DOP853 (m): {gap(co)}"
    )


def part1(repeats: int) -> None:
    print(
        f"1. verification flights: compiled ({flight_integrator.METHOD}, numba) "
        "against CVODES (stacked)"
    )
    flights_row("straight plan", distinct(plan_body("straight"), 7), repeats)
    flights_row("3-segment plan", plan_body("schema"), repeats)


def part2(plans: int) -> None:
    print(f"2. a distinct straight plan in process, CPU per plan (median of {plans})")
    body = plan_body("straight")
    compiled = flight_integrator.fly_compiled
    results: dict[str, list[float]] = {"compiled": [], "cvodes": []}
    k = 1000
    for _ in range(2):  # warm: compiled libraries, integrators, caches
        k += 1
        run_plan_task(distinct(body, k))
    for round_ in range(plans):
        for label in ("compiled", "cvodes") if round_ % 2 == 0 else ("cvodes", "compiled"):
            k += 1
            if label == "cvodes":
                setattr(flight_integrator, "fly_compiled", _unavailable)  # noqa: B010
            try:
                t0 = time.process_time()
                result = run_plan_task(distinct(body, k))
                results[label].append(time.process_time() - t0)
            finally:
                setattr(flight_integrator, "fly_compiled", compiled)  # noqa: B010
            assert result["status"] == "planned", result.get("reason")
    c = statistics.median(results["compiled"])
    v = statistics.median(results["cvodes"])
    print(f"   compiled flights: {1e3 * c:6.2f} ms CPU (target under {TARGET_PLAN_CPU_MS:g} ms)")
    print(f"   CVODES (today):   {1e3 * v:6.2f} ms CPU; ratio {c / v:.2f}")


def part3() -> None:
    """The 6250 s transect of the paper's survey (its first leg), as planned (201
    samples) and resampled every 0.075 s (83 335 samples, the sampling of a short plan:
    the flights' grid and results then grow with the duration): designed (the sweep in
    chunks, tracking.lqr.DESIGN_CHUNK) and flown (every case; the compiled flights in
    chunks of FLIGHT_CHUNK intervals, or CVODES), each in a process of its own, so that
    its peak RSS is its own."""
    import subprocess

    print("3. the 6250 s transect designed and flown, each in a fresh process")
    for sampling in ("planned", "dense"):
        for flights in ("compiled", "cvodes"):
            command = [sys.executable, __file__, "--transect", sampling, "--flights", flights]
            out = subprocess.run(command, capture_output=True, text=True, check=True)
            print(out.stdout.rstrip())
    print("   target: designed and flown under 150 MB")


def transect(sampling: str, flights: str) -> None:
    """One row of part 3, in this process."""
    import resource
    import tracemalloc

    from missions.survey import paper_mission
    from models.actuators import torpedo_inputs
    from models.dynamics import DynamicsModel
    from models.plant import Plant
    from models.trajectory import Trajectory
    from models.vehicle import remus100_paper
    from tracking.lqr import design_tracking, interpolate_reference

    leg = paper_mission().legs[0].plan
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"))
    wrong = verification.perturbed_vehicle(vehicle, 1.2, 0.9)
    assert flight_integrator.compile_flights(
        [plant.dynamics, DynamicsModel(wrong, plant.actuators)]
    )
    flight_integrator.warm_up()
    samples = leg.samples
    if sampling == "dense":
        t = np.append(np.arange(0.0, samples.t_s[-1], 0.075), samples.t_s[-1])
        x, u = interpolate_reference(samples, t)
        samples = Trajectory(t, x[:, 0:3], x[:, 3:7], x[:, 7:13], u)
    options = verification.VerificationOptions(compiled=flights == "compiled")
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tracemalloc.start()
    t0 = time.perf_counter()
    controller = design_tracking(plant, samples)
    t1 = time.perf_counter()
    design_peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.reset_peak()
    checked = verification.verify_tracking(plant, controller, leg.goal_pose, options)
    t2 = time.perf_counter()
    flight_peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    ends = ", ".join(f"{c.name} {c.final_position_error_m:.2e} m" for c in checked.cases)
    print(
        f"   {len(samples.t_s)} samples, flown by {checked.integrator}: design {t1 - t0:.2f} s "
        f"(peak {design_peak:.1f} MiB traced, {len(controller.t_s)} gain times), flights "
        f"{t2 - t1:.2f} s (peak {flight_peak:.1f} MiB traced); peak RSS {rss - rss_before:.0f} "
        f"MiB above the {rss_before:.0f} MiB before the design; {ends}"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--plans", type=int, default=40)
    parser.add_argument("--transect", choices=("planned", "dense"))
    parser.add_argument("--flights", choices=("compiled", "cvodes"), default="compiled")
    args = parser.parse_args()
    if args.transect:
        transect(args.transect, args.flights)
        return
    part1(args.repeats)
    part2(args.plans)
    part3()


if __name__ == "__main__":
    main()
