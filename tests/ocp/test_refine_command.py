"""``auvplan refine``: JSON contract, field-named errors (exit status 2), and the
request-to-problem adapter."""

from __future__ import annotations

import copy
import io
import json
import sys
from typing import Any

import numpy as np
import pytest

from service.cli import main
from service.schemas.refinements import RefineRequest, RefineResponse
from service.usecases.refinement import refinement_problem


def example() -> dict[str, Any]:
    body = copy.deepcopy(RefineRequest.model_config["json_schema_extra"]["examples"][0])
    body["refine"].update(intervals=20)
    return body


def run(request: dict | str, capsys: Any, monkeypatch: Any) -> tuple[int, dict]:
    text = request if isinstance(request, str) else json.dumps(request)
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    status = main(["refine"])
    out, err = capsys.readouterr()
    return status, json.loads(out if status == 0 else err)


def test_example_request_is_refined(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    status, body = run(example(), capsys, monkeypatch)
    assert status == 0
    RefineResponse.model_validate(body)
    assert body["status"] == "solved"
    assert body["solver"] == "ipopt" and body["solver_status"] == "Solve_Succeeded"
    assert body["intervals"] == 20 and body["degree"] == 3
    assert body["iterations"] > 0 and body["solve_time_s"] > 0
    assert body["max_violation"] < 1e-6
    samples = body["samples"]
    assert set(samples) == {"t_s", "position", "quaternion", "velocity", "controls"}
    assert samples["t_s"][-1] == pytest.approx(40.0)
    assert np.allclose(samples["position"][-1], [0.0, 10.0, 10.0], atol=1e-6)
    # re-simulated open loop: measured 1.2e-2 m; 0.1 m is 8x that
    assert body["verification"]["final_position_error_m"] < 0.1
    assert len(body["grid"]["t_s"]) == 21


def test_request_from_a_file(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    body = example()
    body["goal"] = {"position": [10.0, 0.0, 10.0], "euler_deg": [0, 0, 0]}
    body["refine"].update(horizon_s=15.0, intervals=12)
    path = tmp_path / "request.json"
    path.write_text(json.dumps(body))
    assert main(["refine", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "solved"


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"refine": {"intervals": 1}}, "refine.intervals"),
        ({"refine": {"solver": "snopt"}}, "refine.solver"),
        ({"refine": {"horizon_s": [5.0, 1.0]}}, "refine.horizon_s"),
        ({"refine": {"objective": "time", "horizon_s": 10.0}}, "refine.horizon_s"),
        ({"refine": {"max_control_rates": [1.0]}}, "refine.max_control_rates"),
        ({"refine": {"depth_band_m": [20.0, 10.0]}}, "refine.depth_band_m"),
        ({"refine": {"bogus": 1}}, "refine.bogus"),
        ({"goal": {"position": [0.0, 1.0]}}, "goal.position"),
        ({"vehicle": "no-such-vehicle"}, "vehicle"),
    ],
)
def test_bad_input_names_the_field(change, field, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    body = example()
    for key, value in change.items():
        if key == "refine":
            body["refine"] = {"warm_start": "none", **value}
        else:
            body[key] = value
    status, errors = run(body, capsys, monkeypatch)
    assert status == 2
    assert any(e["field"] == field for e in errors["errors"]), errors


def test_not_json_is_exit_2(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    status, errors = run("{not json", capsys, monkeypatch)
    assert status == 2 and errors["errors"]


def test_adapter_defaults_horizon_and_current() -> None:
    body = example()
    body["refine"] = {"warm_start": "none", "objective": "weighted"}
    body["current_ned_mps"] = [0.0, 0.1, 0.0]
    problem, options, warm, _ = refinement_problem(RefineRequest.model_validate(body))
    assert warm is None
    assert not problem.horizon.is_fixed  # free within [0.2, 2] times the estimate
    assert problem.horizon.maximum_s == pytest.approx(10 * problem.horizon.minimum_s)
    np.testing.assert_allclose(problem.current_ned, [0.0, 0.1, 0.0])
    assert problem.limits.max_speed_mps == 2.0
    assert options.intervals == 50 and options.solver == "ipopt"


def test_ideal_fluid_drops_the_drag() -> None:
    body = example()
    body["fluid"] = "ideal"
    problem, _, _, _ = refinement_problem(RefineRequest.model_validate(body))
    assert np.all(problem.vehicle.drag == 0)


def test_best_initial_guess_solves_from_both_and_says_which(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """``warm_start: "best"``: the kinematic plan and the straight line both start a
    solve; the response keeps the better and its notes name the start and both
    objectives; its objective is that of the better single start."""
    body = example()
    body["refine"].update(warm_start="best", horizon_s=40.0, intervals=20)  # one problem
    status, best = run(body, capsys, monkeypatch)
    assert status == 0, best
    notes = [n for n in best["notes"] if "from both initial guesses" in n]
    assert len(notes) == 1
    singles = {}
    for start in ("plan", "none"):
        body["refine"]["warm_start"] = start
        status, single = run(body, capsys, monkeypatch)
        assert status == 0, single
        singles[start] = single
    solved = [s for s in singles.values() if s["status"] == "solved"]
    assert best["status"] == "solved" and solved
    assert best["objective"] == pytest.approx(min(s["objective"] for s in solved), rel=1e-6)
    kept = "kinematic plan" if best["warm_started"] else "straight line"
    assert kept in notes[0]
