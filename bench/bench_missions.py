"""Benchmarks of geographic surveys and their exports.

Prints wall-clock medians (s) and ratios against a baseline measured in the same
process; no timed asserts.  Run with ``.venv/bin/python bench/bench_missions.py``
(``--quick`` for one repeat).

- an IMC-style 2 km square (REMUS 100, surge and rudder) at 20 m spacing (199 legs)
  against 2 m spacing (1999 legs): congruent legs are planned once, so the ratio
  should stay near the ratio of the leg counts (10) or below, not grow with distinct
  plans;
- the size of the survey response per leg (bytes of JSON), which with
  ``max_survey_legs`` bounds a response;
- the route and the six mission files of the 1999-leg survey against planning it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from missions.exports.formats import FORMATS  # noqa: E402
from missions.route import route_from_survey  # noqa: E402
from service.schemas.survey import SurveyRequest  # noqa: E402
from service.usecases.survey import build_survey  # noqa: E402
from service.usecases.survey import run as run_survey  # noqa: E402


def request(spacing_m: float) -> SurveyRequest:
    return SurveyRequest.model_validate(
        {
            "vehicle": "remus100-paper",
            "actuators": {"preset": "torpedo-surge-rudder"},
            "fluid": "viscous",
            "area": {
                "corner": {"latitude_deg": 41.5, "longitude_deg": -70.7},
                "bearing_deg": 0.0,
                "length_m": 2000.0,
                "width_m": 2000.0,
                "lane_spacing_m": spacing_m,
                "depth_m": 10.0,
            },
            "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
            "average_speed_mps": 1.6,
        }
    )


def median_time(f, repeats: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    repeats = 1 if parser.parse_args().quick else 3
    small, large = request(20.0), request(2.0)
    t_small = median_time(lambda: run_survey(small), repeats)
    t_large = median_time(lambda: run_survey(large), repeats)
    answer = run_survey(large)
    per_leg = len(answer.model_dump_json()) / len(answer.legs)
    print(
        f"survey 199 legs: {t_small:.2f} s; 1999 legs: {t_large:.2f} s; "
        f"ratio {t_large / t_small:.1f} (legs 10.0)"
    )
    print(f"response: {per_leg:.0f} bytes per leg ({len(answer.legs)} legs)")
    survey, _, origin = build_survey(large)
    assert origin is not None
    t_route = median_time(lambda: route_from_survey(survey, origin), repeats)
    route = route_from_survey(survey, origin)
    t_files = median_time(lambda: [f.render(route) for f in FORMATS.values()], repeats)
    print(
        f"route of 1999 legs: {t_route:.2f} s, six files: {t_files:.2f} s "
        f"({len(route.t_s)} waypoints); against planning: {(t_route + t_files) / t_large:.2f}"
    )


if __name__ == "__main__":
    main()
