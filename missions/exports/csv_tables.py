"""CSV tables of a sampled trajectory: the controls against time, and every sample."""

from __future__ import annotations

import csv
import io
import math

from missions.exports.table import VELOCITY_COLUMNS, TrajectoryTable


def _format(value: float) -> str:
    return "" if not math.isfinite(value) else repr(float(value))


def _control_headers(table: TrajectoryTable) -> list[str]:
    return [
        f"{name}_{unit.replace(' ', '')}" if unit else name
        for name, unit in zip(table.control_names, table.control_units, strict=True)
    ]


def controls_csv(table: TrajectoryTable) -> str:
    """``t_s`` and one column per control (header ``name_unit``)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["t_s", *_control_headers(table)])
    for k, t in enumerate(table.t_s):
        writer.writerow([_format(t), *(_format(c) for c in table.controls[k])])
    return out.getvalue()


def samples_csv(table: TrajectoryTable) -> str:
    """Time, NED position, quaternion, ZYX Euler angles, body velocity and controls."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(
        [
            "t_s",
            "north_m",
            "east_m",
            "down_m",
            "qw",
            "qx",
            "qy",
            "qz",
            "roll_deg",
            "pitch_deg",
            "yaw_deg",
            *VELOCITY_COLUMNS,
            *_control_headers(table),
        ]
    )
    euler = table.euler_deg
    for k, t in enumerate(table.t_s):
        row = [t, *table.position[k], *table.quaternion[k], *euler[k], *table.velocity[k]]
        writer.writerow([_format(v) for v in [*row, *table.controls[k]]])
    return out.getvalue()
