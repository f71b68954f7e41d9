"""``auvplan plan`` and ``auvplan survey``: JSON in, JSON out, bad input named."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from service.cli import main

BASE: dict[str, Any] = {
    "vehicle": "remus100-paper",
    "actuators": {"coordinates": [1, 2, 3, 4, 5, 6]},
    "fluid": "ideal",
    "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
    "goal": {"position": [4.0, 1.0, 11.0], "quaternion": [2.0, 0.0, 0.0, 0.4]},
    "limits": {"max_speed_mps": 1.0, "max_angular_rate_radps": 0.5},
    "sample_dt_s": 0.5,
}


def run(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, command: str, request: Any
) -> tuple[int, Any, Any]:
    path = tmp_path / "request.json"
    path.write_text(request if isinstance(request, str) else json.dumps(request))
    status = main([command, str(path)])
    out, err = capsys.readouterr()
    return (
        status,
        json.loads(out) if out.strip() else None,
        json.loads(err) if err.strip() else None,
    )


def test_plan_prints_the_contract(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, body, _ = run(capsys, tmp_path, "plan", BASE)
    assert status == 0
    assert body["status"] == "planned"
    for key in ("reason", "input_fields", "segments", "samples", "verification"):
        assert key in body
    (segment,) = body["segments"]
    for key in ("field", "extent", "duration_s", "t_start_s", "profile", "coefficients"):
        assert key in segment
    assert len(segment["coefficients"]) == 6 and len(segment["coefficients"][0]) == 5
    samples = body["samples"]
    n = len(samples["t_s"])
    assert n > 2
    for key, width in (("position", 3), ("quaternion", 4), ("velocity", 6), ("controls", 6)):
        assert len(samples[key]) == n and len(samples[key][0]) == width
    # the quaternion was normalised: the last sample is the goal's attitude
    q = np.array([2.0, 0.0, 0.0, 0.4]) / np.hypot(2.0, 0.4)
    np.testing.assert_allclose(samples["quaternion"][-1], q, atol=1e-9)
    np.testing.assert_allclose(samples["position"][-1], [4.0, 1.0, 11.0], atol=1e-9)
    v = body["verification"]
    assert v["final_position_error_m"] < 1e-5 and v["final_attitude_error_rad"] < 1e-5


def test_plan_reads_stdin(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps({**BASE, "goal": BASE["start"]})))
    assert main(["plan"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert body["status"] == "planned" and body["segments"] == []  # start = goal: empty plan


def test_unreachable_goal_is_an_answer(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    request = {
        **BASE,
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "goal": {"position": [20.0, 0.0, 15.0], "euler_deg": [0, 10, 0]},
    }
    status, body, _ = run(capsys, tmp_path, "plan", request)
    assert status == 0
    assert body["status"] == "unreachable"
    assert "heave (depth)" in body["unreachable_directions"]
    assert "pitch" in body["unreachable_directions"]
    assert body["closest"]["position"][2] == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"limits": {"max_speed_mps": 0.0, "max_angular_rate_radps": 0.5}}, "limits.max_speed_mps"),
        ({"goal": {"position": [0, 0, 0], "quaternion": [0, 0, 0, 0]}}, "goal"),
        ({"sample_dt_s": -1.0}, "sample_dt_s"),
        ({"profile": "septic"}, "profile"),
        ({"fluid": "honey"}, "fluid"),
    ],
)
def test_bad_plan_requests_name_the_field(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, change: dict[str, Any], field: str
) -> None:
    status, body, err = run(capsys, tmp_path, "plan", {**BASE, **change})
    assert status == 2 and body is None
    assert any(e["field"].startswith(field) for e in err["errors"]), err


def test_nan_is_rejected(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    text = json.dumps(BASE).replace('"position": [4.0, 1.0, 11.0]', '"position": [NaN, 1.0, 11.0]')
    status, _, err = run(capsys, tmp_path, "plan", text)
    assert status == 2
    assert any(e["field"].startswith("goal.position") for e in err["errors"]), err


def test_survey_command(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    request = {
        "vehicle": "remus100-paper",
        "actuators": {"coordinates": [1]},
        "fluid": "viscous",
        "area": {"origin_ned": [0, 0, 5], "length_m": 40.0, "width_m": 10.0, "swath_width_m": 10.0},
        "limits": {"max_speed_mps": 1.0, "max_angular_rate_radps": 0.3},
        "average_speed_mps": 0.5,
    }
    status, body, _ = run(capsys, tmp_path, "survey", request)
    assert status == 0
    assert body["lane_count"] == 2 and [leg["kind"] for leg in body["legs"]] == [
        "transect",
        "turn",
        "transect",
    ]
    assert body["needs_refinement"] == [1] and not body["exact"]
    assert body["legs"][0]["duration_s"] == pytest.approx(80.0)  # 40 m at 0.5 m/s average
    bad = {**request, "area": {**request["area"], "overlap": 1.5}}
    status, _, err = run(capsys, tmp_path, "survey", bad)
    assert status == 2 and any(e["field"].startswith("area") for e in err["errors"])
