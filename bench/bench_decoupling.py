"""Benchmark of the decoupling analysis.

For every non-empty subset of the six coordinate inputs (REMUS and a kinetically
unique metric) and the paper's torpedo sets, in both fluids: the median time of a
cold analysis (cache cleared) and of a cached one, and their ratio.  Target: a cold
median under 100 ms for any set of up to six inputs on this machine.

Run: ``.venv/bin/python bench/bench_decoupling.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

from models import actuators as act
from models.decoupling import analyse_decoupling, clear_cache
from models.plant import Plant
from models.vehicle import diagonal_vehicle, remus100_paper

TARGET_S = 0.100


def median_time(call, repeats: int, *, cold: bool) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        if cold:
            clear_cache()
        else:
            call()
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    remus = remus100_paper()
    unique = diagonal_vehicle("unique", 30.0, [50, 40, 70, 3, 5, 2], [10, 20, 30, 1, 2, 3])
    cases = []
    for vehicle in (remus, unique):
        for k in range(1, 7):
            for subset in itertools.combinations(range(1, 7), k):
                cases.append(
                    (
                        f"{vehicle.name} I{''.join(map(str, subset))}",
                        vehicle,
                        act.coordinate_inputs(vehicle, subset),
                    )
                )
    for preset in sorted(act.TORPEDO_PRESETS):
        cases.append((f"remus {preset}", remus, act.torpedo_inputs(remus, preset)))

    print(f"{'case':44s} {'fluid':8s} {'cold ms':>8s} {'cached ms':>10s} {'cached/cold':>12s}")
    worst = 0.0
    ratios = []
    for name, vehicle, actuators in cases:
        for fluid in ("ideal", "viscous"):
            plant = Plant(vehicle, actuators, fluid)

            def call(p=plant):  # type: ignore[no-untyped-def]
                return analyse_decoupling(p)

            cold = median_time(call, args.repeats, cold=True)
            cached = median_time(call, args.repeats, cold=False)
            worst = max(worst, cold)
            ratios.append(cached / cold)
            if name.startswith("remus torpedo") or actuators.size in (1, 5, 6) or cold > 0.05:
                print(
                    f"{name:44s} {fluid:8s} {1e3 * cold:8.2f} {1e3 * cached:10.4f} "
                    f"{cached / cold:12.2e}"
                )
    print(
        f"\n{len(cases) * 2} analyses; worst cold median {1e3 * worst:.1f} ms "
        f"(target {1e3 * TARGET_S:.0f} ms: {'met' if worst < TARGET_S else 'MISSED'}); "
        f"median cached/cold ratio {statistics.median(ratios):.2e}"
    )


if __name__ == "__main__":
    main()
