"""WGS-84 latitude, longitude and altitude against the service's local NED frame.

NED offsets from a geodetic origin are turned into latitude and longitude with the
local radii of curvature of the ellipsoid at the origin (exact to first order: well
under a centimetre over a few kilometres); altitude is the origin's altitude minus
the depth.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

WGS84_A_M = 6_378_137.0
WGS84_F = 1 / 298.257223563
WGS84_E2 = WGS84_F * (2 - WGS84_F)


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
