"""Exports on a synthetic trajectory: CSV and the PNG figure (the mission files and
geodesy: test_mission_exports.py, test_geodesy.py)."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from missions.exports.csv_tables import controls_csv, samples_csv
from missions.exports.figure import figure_png
from missions.exports.table import TrajectoryTable


@pytest.fixture
def table() -> TrajectoryTable:
    t = np.linspace(0.0, 10.0, 51)
    position = np.column_stack([t, np.sin(t), 0.1 * t])
    yaw = 0.1 * t
    quaternion = np.column_stack([np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)])
    velocity = np.tile([1.0, 0, 0, 0, 0, 0.1], (len(t), 1))
    controls = np.column_stack([np.cos(t), np.sin(t)])
    return TrajectoryTable(
        t,
        position,
        quaternion,
        velocity,
        controls,
        ("T1", "T5"),
        ("N", "N"),
        title="synthetic",
        breaks_s=(5.0,),
    )


def test_controls_csv(table: TrajectoryTable) -> None:
    rows = list(csv.reader(io.StringIO(controls_csv(table))))
    assert rows[0] == ["t_s", "T1_N", "T5_N"]
    assert len(rows) == 52
    assert np.allclose([float(v) for v in rows[11]], [2.0, np.cos(2.0), np.sin(2.0)])


def test_samples_csv_has_pose_velocity_and_controls(table: TrajectoryTable) -> None:
    rows = list(csv.DictReader(io.StringIO(samples_csv(table))))
    assert len(rows) == 51
    last = rows[-1]
    assert float(last["north_m"]) == pytest.approx(10.0)
    assert float(last["down_m"]) == pytest.approx(1.0)
    assert float(last["yaw_deg"]) == pytest.approx(np.degrees(1.0))
    assert float(last["r_radps"]) == pytest.approx(0.1)
    assert float(last["T5_N"]) == pytest.approx(np.sin(10.0))


def test_missing_values_are_empty_cells() -> None:
    table = TrajectoryTable.from_lists([0, 1], [[0, 0, 0], [1, 0, 0]], None, None, None, [])
    rows = list(csv.DictReader(io.StringIO(samples_csv(table))))
    assert rows[0]["u_mps"] == "" and rows[0]["qw"] == "1.0"


def test_figure_is_a_png(table: TrajectoryTable) -> None:
    png = figure_png(table)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert width == 1000 and height == 800  # 10 x (4 + 2 m) inches at 100 dpi
