"""GeoJSON (RFC 7946) of a sampled trajectory.

Positions are ``[longitude, latitude, altitude]`` in degrees and metres on WGS 84,
from the NED positions and the geodetic origin of the NED frame
(:mod:`missions.geodesy`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from missions.exports.table import TrajectoryTable
from missions.geodesy import ned_to_geodetic

Array = NDArray[np.float64]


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
