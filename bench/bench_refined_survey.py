"""What refining a survey's turn-arounds costs (``refine_turns``, the refined-survey job).

Prints wall-clock medians (s) and ratios against the synchronous survey of the same
request, measured in the same process; no timed asserts.  Run with
``.venv/bin/python bench/bench_refined_survey.py`` (``--quick`` for one repeat).

- the test survey (tests/service/test_refined_survey.py): 4 lanes of 20 m, 30 m apart,
  REMUS 100 with surge and rudder bounded by 20 N and 10 N, 40 intervals: 3 turns, 2
  distinct solves;
- the same at 10 lanes (9 turns): congruent turns are solved once, so still 2 solves
  and the cost should hardly grow;
- the first refined survey of a process, which builds the NLPs (casadi's transcription
  and IPOPT's set-up), against the later ones, which take them from the cache (a job's
  solver process keeps its cache between jobs);
- the schema's GeoJSON survey on the physical REMUS 100 (``remus100-fins``, 8 turns, 2
  solves from trim to trim under the keep-in) against its survey of library turns.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.schemas.survey import SurveyRequest  # noqa: E402
from service.usecases.survey import run as run_survey  # noqa: E402
from service.usecases.survey import run_refined as run_refined_survey  # noqa: E402
from tests.service.test_refined_survey import survey_body  # noqa: E402


def request(lanes: int, refined: bool) -> SurveyRequest:
    body = survey_body(lanes)
    body["tracking"] = {"include_gains": False}
    if not refined:
        body.pop("refine_turns")
    return SurveyRequest.model_validate(body)


def timed(call: object, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    repeats = 1 if parser.parse_args().quick else 3
    t0 = time.perf_counter()
    first = run_refined_survey(request(4, True))
    cold = time.perf_counter() - t0
    assert first.refinement is not None
    print(
        f"first refined survey of the process (4 lanes, NLPs built): {cold:.2f} s, "
        f"{first.refinement.solves} solves, status {first.refinement.status}"
    )
    for lanes in (4, 10):
        sync = timed(lambda lanes=lanes: run_survey(request(lanes, False)), repeats)
        refined = timed(lambda lanes=lanes: run_refined_survey(request(lanes, True)), repeats)
        out = run_refined_survey(request(lanes, True))
        assert out.refinement is not None
        print(
            f"{lanes} lanes ({out.refinement.turns} turns, {out.refinement.solves} solves): "
            f"synchronous survey {sync:.3f} s, refined {refined:.2f} s, "
            f"ratio {refined / sync:.1f}; status {out.refinement.status}"
        )
    physical_ratio()


def physical_request(refined: bool) -> SurveyRequest:
    """The schema's GeoJSON survey (9 lanes, 8 turns) on the physical REMUS 100."""
    import copy

    body = copy.deepcopy(SurveyRequest.model_config["json_schema_extra"]["examples"][1])
    body.update(vehicle="remus100", actuators={"preset": "remus100-fins"})
    body.pop("limits", None)
    body.pop("average_speed_mps", None)
    body["tracking"] = {"include_gains": False}
    if refined:
        body["refine_turns"] = {"intervals": 40}
    return SurveyRequest.model_validate(body)


def physical_ratio() -> None:
    """The physical vehicle's refined survey against its survey of library turns (one
    run each: the library is built or loaded by the first)."""
    run_survey(physical_request(False))  # the maneuver library, built or loaded
    sync = timed(lambda: run_survey(physical_request(False)), 1)
    refined = timed(lambda: run_refined_survey(physical_request(True)), 1)
    out = run_refined_survey(physical_request(True))
    assert out.refinement is not None
    print(
        f"remus100 GeoJSON survey ({out.refinement.turns} turns, {out.refinement.solves} "
        f"solves, keep-in): library turns {sync:.2f} s, refined {refined:.2f} s, ratio "
        f"{refined / sync:.1f}; status {out.refinement.status}"
    )


if __name__ == "__main__":
    main()
