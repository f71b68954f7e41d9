"""CSV tables of a sampled trajectory: the controls against time, and every sample."""

from __future__ import annotations

import csv
import io
import math

from missions.exports.table import VELOCITY_COLUMNS, TrajectoryTable
from tracking.errors import ERROR_NAMES, ERROR_UNITS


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


def gains_csv(table: TrajectoryTable) -> str:
    """The tracking gains: one row per gain time and input, ``t_s``, ``input``, its unit,
    then the 12 gains on the error state ``e = [R_r^T (p - p_r), log(R_r^T R), nu - nu_r,
    Omega - Omega_r]`` (header ``K_<error>_per_<unit>``: the input's unit per unit of that
    error).  The gain of a row holds from its ``t_s`` to the next row's.  Empty of rows
    when the response has no gains (the service asks for a plan's gains whatever its
    ``include_gains``, and answers 409 for a refinement without them)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    columns = [
        f"K_{name}_per_{unit.replace('/', 'p')}"
        for name, unit in zip(ERROR_NAMES, ERROR_UNITS, strict=True)
    ]
    writer.writerow(["t_s", "input", "unit", *columns])
    if table.gains is None or table.gain_t_s is None:
        return out.getvalue()
    for k, t in enumerate(table.gain_t_s):
        for a, name in enumerate(table.control_names):
            unit = table.control_units[a]
            writer.writerow([_format(t), name, unit, *(_format(g) for g in table.gains[k, a])])
    return out.getvalue()
