"""Exports of a sampled trajectory: CSV tables, a PNG figure, GeoJSON.

The figure follows the paper's Figures 2 to 5: the path seen from above (east
against north) and from the side (north against depth, depth increasing
downwards), and each control against time.  matplotlib's object API with the Agg
canvas: no pyplot state, safe in the server's threads.

GeoJSON (RFC 7946) positions are ``[longitude, latitude, altitude]`` in degrees and
metres on WGS 84.  NED offsets from a geodetic origin are turned into latitude and
longitude with the local radii of curvature of the ellipsoid at the origin (exact
to first order: well under a centimetre over a few kilometres), altitude is the
origin's altitude minus the depth.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx

Array = NDArray[np.float64]

WGS84_A_M = 6_378_137.0
WGS84_F = 1 / 298.257223563
WGS84_E2 = WGS84_F * (2 - WGS84_F)

VELOCITY_COLUMNS = ("u_mps", "v_mps", "w_mps", "p_radps", "q_radps", "r_radps")


@dataclass(frozen=True)
class TrajectoryTable:
    """Rows are samples: ``t_s (N,)``, NED ``position (N, 3)`` (m), quaternions
    ``(N, 4)`` ``(w, x, y, z)`` body to NED, body ``velocity (N, 6)``, ``controls (N, m)``
    in ``control_units``.  ``breaks_s`` marks segment boundaries on the figure."""

    t_s: Array
    position: Array
    quaternion: Array
    velocity: Array
    controls: Array
    control_names: tuple[str, ...]
    control_units: tuple[str, ...]
    title: str = ""
    breaks_s: tuple[float, ...] = field(default_factory=tuple)

    @classmethod
    def from_result(
        cls, result: dict[str, Any], units: Sequence[str], title: str
    ) -> TrajectoryTable:
        """The table of a plan or refinement response (its ``samples``); segment starts,
        where the response has segments, become the breaks of the figure."""
        samples = result["samples"]
        names = result["input_names"]
        return cls.from_lists(
            samples["t_s"],
            samples["position"],
            samples["quaternion"],
            samples["velocity"],
            samples["controls"],
            names,
            units if len(units) == len(names) else None,
            title=title,
            breaks_s=tuple(float(s["t_start_s"]) for s in result.get("segments", [])[1:]),
        )

    @classmethod
    def from_lists(
        cls,
        t_s: Sequence[float],
        position: Sequence[Sequence[float]],
        quaternion: Sequence[Sequence[float]] | None,
        velocity: Sequence[Sequence[float]] | None,
        controls: Sequence[Sequence[float]] | None,
        control_names: Sequence[str],
        control_units: Sequence[str] | None = None,
        **kwargs: Any,
    ) -> TrajectoryTable:
        n = len(t_s)
        m = len(control_names)
        table = cls(
            t_s=np.asarray(t_s, dtype=float).reshape(n),
            position=np.asarray(position, dtype=float).reshape(n, 3),
            quaternion=(
                np.tile([1.0, 0, 0, 0], (n, 1))
                if quaternion is None
                else np.asarray(quaternion, dtype=float).reshape(n, 4)
            ),
            velocity=(
                np.full((n, 6), np.nan)
                if velocity is None
                else np.asarray(velocity, dtype=float).reshape(n, 6)
            ),
            controls=(
                np.zeros((n, 0)) if controls is None else np.asarray(controls, float).reshape(n, m)
            ),
            control_names=tuple(control_names),
            control_units=tuple(control_units) if control_units is not None else ("",) * m,
            **kwargs,
        )
        return table

    @property
    def euler_deg(self) -> Array:
        """``(N, 3)`` ZYX ``(roll, pitch, yaw)`` in degrees."""
        out = np.empty((len(self.t_s), 3))
        for k, q in enumerate(self.quaternion):
            norm = np.linalg.norm(q)
            if not np.isfinite(norm) or norm == 0:
                out[k] = np.nan
                continue
            out[k] = np.degrees(rotation_to_euler_zyx(quaternion_to_rotation(q / norm)))
        return out


# =============================================================================
# CSV
# =============================================================================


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


# =============================================================================
# Figure
# =============================================================================


def figure_png(table: TrajectoryTable, *, dpi: int = 100) -> bytes:
    """The path from above and from the side, and each control against time."""
    m = len(table.control_names)
    fig = Figure(figsize=(10, 4 + 2 * max(m, 1)), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1 + max(m, 1), 2, height_ratios=[2.2] + [1] * max(m, 1))
    north, east, down = table.position.T

    above = fig.add_subplot(grid[0, 0])
    above.plot(east, north, color="tab:blue")
    above.plot(east[:1], north[:1], "o", color="tab:green", label="start")
    above.plot(east[-1:], north[-1:], "s", color="tab:red", label="goal")
    above.set_xlabel("east (m)")
    above.set_ylabel("north (m)")
    above.set_title("path from above")
    above.set_aspect("equal", adjustable="datalim")
    above.grid(True, alpha=0.3)
    above.legend(loc="best", fontsize="small")

    side = fig.add_subplot(grid[0, 1])
    side.plot(north, down, color="tab:blue")
    side.plot(north[:1], down[:1], "o", color="tab:green")
    side.plot(north[-1:], down[-1:], "s", color="tab:red")
    side.set_xlabel("north (m)")
    side.set_ylabel("depth (m)")
    side.set_title("path from the side")
    if not side.yaxis_inverted():
        side.invert_yaxis()  # depth grows downwards, as in NED
    side.grid(True, alpha=0.3)

    if m == 0:
        empty = fig.add_subplot(grid[1, :])
        empty.text(0.5, 0.5, "no controls", ha="center", va="center")
        empty.set_axis_off()
    first = None
    for a in range(m):
        ax = fig.add_subplot(grid[1 + a, :], sharex=first)
        first = first or ax
        ax.plot(table.t_s, table.controls[:, a], color="tab:purple")
        for t in table.breaks_s:
            ax.axvline(t, color="0.6", linewidth=0.8, linestyle=":")
        unit = table.control_units[a]
        ax.set_ylabel(f"{table.control_names[a]} ({unit})" if unit else table.control_names[a])
        ax.grid(True, alpha=0.3)
        if a == m - 1:
            ax.set_xlabel("time (s)")
    if table.title:
        fig.suptitle(table.title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()


# =============================================================================
# GeoJSON
# =============================================================================


def ned_to_geodetic(
    ned: Array, latitude_deg: float, longitude_deg: float, altitude_m: float = 0.0
) -> Array:
    """``(N, 3)`` NED offsets (m) to ``(N, 3)`` ``(longitude, latitude, altitude)``."""
    lat = math.radians(latitude_deg)
    sin2 = math.sin(lat) ** 2
    meridian = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * sin2) ** 1.5
    normal = WGS84_A_M / math.sqrt(1 - WGS84_E2 * sin2)
    ned = np.asarray(ned, dtype=float).reshape(-1, 3)
    d_lat = np.degrees(ned[:, 0] / (meridian + altitude_m))
    d_lon = np.degrees(ned[:, 1] / ((normal + altitude_m) * math.cos(lat)))
    lon = (longitude_deg + d_lon + 180.0) % 360.0 - 180.0
    return np.column_stack([lon, latitude_deg + d_lat, altitude_m - ned[:, 2]])


def path_geojson(
    table: TrajectoryTable,
    latitude_deg: float,
    longitude_deg: float,
    altitude_m: float = 0.0,
    *,
    max_points: int = 2000,
) -> dict[str, Any]:
    """A FeatureCollection: the path (LineString, with times) and its start and goal."""
    n = len(table.t_s)
    keep = np.unique(np.linspace(0, n - 1, min(n, max_points)).round().astype(int))
    coords = ned_to_geodetic(table.position[keep], latitude_deg, longitude_deg, altitude_m)

    def point(xyz: Array) -> list[float]:
        return [round(float(xyz[0]), 9), round(float(xyz[1]), 9), round(float(xyz[2]), 3)]

    line = [point(c) for c in coords]
    return {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": line},
                "properties": {
                    "name": table.title or "path",
                    "times_s": [round(float(t), 6) for t in table.t_s[keep]],
                    "duration_s": float(table.t_s[-1] - table.t_s[0]) if n else 0.0,
                    "origin": [longitude_deg, latitude_deg, altitude_m],
                },
            },
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": line[0]},
                "properties": {"name": "start", "t_s": float(table.t_s[0])},
            },
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": line[-1]},
                "properties": {"name": "goal", "t_s": float(table.t_s[-1])},
            },
        ],
    }
