"""``auvplan decoupling``: JSON contract and field-named errors (exit status 2)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from service.cli import main
from tests.oracles import kirchhoff_velocity_rate


def run(
    request: dict | str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> tuple[int, dict]:
    text = request if isinstance(request, str) else json.dumps(request)
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    status = main(["decoupling"])
    out, err = capsys.readouterr()
    return status, json.loads(out if status == 0 else err)


def test_surge_and_rudder_response(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    status, body = run(
        {
            "vehicle": "remus100-paper",
            "actuators": {"preset": "torpedo-surge-rudder"},
            "fluid": "viscous",
            "candidates": [[1, 0, 0, 0, 0, 0], [0.2, 0.1, 0, 0, 0, -1]],
        },
        capsys,
        monkeypatch,
    )
    assert status == 0
    assert body["input_names"] == ["T1", "T5"] and len(body["input_fields"]) == 2
    assert sorted(f["kind"] for f in body["families"]) == ["ray", "ray", "subspace"]
    # each member, checked independently: nabla~_V V = -V' of Kirchhoff's free motion
    # plus G^-1 D V|V| lies in span Y (the paper's G and D, eq. 42)
    G = np.diag([31.43, 66.0, 66.0, 0.0704, 4.88, 4.88])
    D = np.array([3.9, 131.0, 131.0, 0.13, 188.0, 94.0])
    basis, _ = np.linalg.qr(np.array(body["input_fields"]).T)
    for family in body["families"]:
        assert family["members"]
        for V in map(np.asarray, family["members"]):
            acceleration = -kirchhoff_velocity_rate(G, V) + np.linalg.solve(G, D * V * np.abs(V))
            off = acceleration - basis @ (basis.T @ acceleration)
            # measured 3.2e-16 and 5.6e-17 (3 members): bounds 10x, at rounding
            assert np.linalg.norm(off) <= 3e-15 * max(np.linalg.norm(acceleration), 1.0)
            assert np.linalg.norm(V - basis @ (basis.T @ V)) <= 6e-16  # V in span Y
    surge, paper_turn = body["candidates"]
    assert surge["in_span"] and surge["decoupling"] and surge["residual"] == 0.0
    assert not paper_turn["in_span"] and not paper_turn["decoupling"]
    assert body["lie_algebra_dimension"] == 3 and not body["kinematically_controllable"]
    assert body["missing_direction_names"] == ["heave", "roll", "pitch"]


def test_vehicle_parameters_full_metric_and_explicit_fields(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    metric = (np.diag([31.43, 66, 66, 0.0704, 4.88, 4.88]) + 0.01 * np.ones((6, 6))).tolist()
    status, body = run(
        {
            "vehicle": {"mass_kg": 30.5, "metric": metric, "drag": [3.9, 131, 131, 0.13, 188, 94]},
            "actuators": {
                "fields": [[0.03, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0.2]],
                "names": ["prop", "rudder"],
                "max_controls": [20, 5],
            },
            "fluid": "ideal",
        },
        capsys,
        monkeypatch,
    )
    assert status == 0 and body["input_names"] == ["prop", "rudder"]
    # the coupled metric leaves no decoupling field in span Y: no family at all
    assert body["families"] == []
    assert body["lie_algebra_dimension"] == 0
    # independently (Kirchhoff's equations: nabla_V V = -V' of the free motion), every
    # direction V of span Y has nabla_V V well outside span Y; the least relative part
    # outside is 0.707 (at V = e_u), measured over 721 directions
    G = np.asarray(metric)
    Y = np.array(body["input_fields"]).T
    basis, _ = np.linalg.qr(Y)
    outside = []
    for angle in np.linspace(0.0, np.pi, 721):
        V = np.cos(angle) * Y[:, 0] / np.linalg.norm(Y[:, 0])
        V = V + np.sin(angle) * Y[:, 1] / np.linalg.norm(Y[:, 1])
        acceleration = -kirchhoff_velocity_rate(G, V)
        off = acceleration - basis @ (basis.T @ acceleration)
        outside.append(np.linalg.norm(off) / np.linalg.norm(acceleration))
    assert min(outside) > 0.5


@pytest.mark.parametrize(
    ("request_body", "field"),
    [
        ({"vehicle": "nope", "actuators": {"coordinates": [1]}}, "vehicle"),
        ({"actuators": {"coordinates": [1, 9]}}, "actuators.coordinates[1]"),
        ({"actuators": {"coordinates": [1, 1]}}, "actuators.coordinates"),
        ({"actuators": {"preset": "torpedo-surge-rudder", "coordinates": [1]}}, "actuators"),
        ({"actuators": {"fields": [[1, 0, 0]]}}, "actuators.fields[0]"),
        ({"actuators": {"fields": [[0, 0, 0, 0, 0, 0]]}}, "actuators.fields[0]"),
        ({"actuators": {"coordinates": [1]}, "candidates": [[0, 0, 0, 0, 0, 0]]}, "candidates[0]"),
        ('{"actuators": {"fields": [[NaN, 0, 0, 0, 0, 0]]}}', "actuators.fields[0][0]"),
        ({"actuators": {"coordinates": [1]}, "fluid": "honey"}, "fluid"),
        (
            {"actuators": {"preset": "torpedo-surge-rudder", "parameters": {"fin": 1}}},
            "actuators.parameters.fin",
        ),
        (
            {"actuators": {"coordinates": [1], "parameters": {"yaw_gain": 1}}},
            "actuators.parameters",
        ),
        (
            {"actuators": {"coordinates": [1]}, "candidates": [[True, 0, 0, 0, 0, 0]]},
            "candidates[0][0]",
        ),
        ({"actuators": {"coordinates": [True]}}, "actuators.coordinates[0]"),
        ({"actuators": {"coordinates": [1, 2]}, "colour": "red"}, "colour"),
    ],
)
def test_bad_requests_name_the_field(request_body, field, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    status, body = run(request_body, capsys, monkeypatch)
    assert status == 2
    assert any(e["field"] == field for e in body["errors"]), body


def test_console_script_reads_a_file(tmp_path: Path) -> None:
    request = tmp_path / "request.json"
    request.write_text(json.dumps({"actuators": {"coordinates": [1, 5, 6]}}))
    done = subprocess.run(
        [sys.executable, "-m", "service.cli", "decoupling", str(request)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["kinematically_controllable"] is True
    missing = subprocess.run(
        [sys.executable, "-m", "service.cli", "decoupling", str(tmp_path / "absent.json")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert missing.returncode == 2 and "request" in missing.stderr
