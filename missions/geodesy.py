"""WGS-84 latitude and longitude against the service's local NED frame at an origin.

The service plans in a local frame: ``north`` and ``east`` (m) on the plane tangent to
the WGS-84 ellipsoid at a geodetic origin, and ``depth`` (m, positive down) below the
sea surface.  The conversions go through :mod:`pymap3d` (geodetic to ECEF to the
local tangent plane on the WGS-84 ellipsoid), not through hand-written formulas.

Depth is carried apart from the ellipsoidal height.  The horizontal coordinates of a
point are those of the point of the sea surface straight above it (along the normal of
the ellipsoid), and the depth is measured along that normal.  A vertical dive keeps
``north`` and ``east``; a vehicle at constant depth follows the curved surface, which
falls below the tangent plane by about ``s**2 / (2 R)``: 7.9 m at 10 km.  That drop is
not part of the planning frame (it would read as a 7.9 m dive); only a conversion to
ECEF or to a true tangent-plane height would show it.

The sea surface is taken as the surface parallel to the ellipsoid at the origin's
``surface_altitude_m`` (the geoid's height there, 0 by default: the ellipsoid); over a
survey the geoid's slope changes that height by centimetres to decimetres, well below
what the vehicles' navigation resolves.

Accuracy: the tangent plane is exact (pymap3d's closed forms); what differs from a
distance along the surface is the projection, ``s - R sin(s / R)`` or about
``s**3 / (6 R**2)``: 4 mm at 10 km.  Spherical shortcuts (``north = R dlat``, ``east =
R cos(lat) dlon`` on one radius) are off by metres to tens of metres at 10 km, because
the ellipsoid's radii of curvature run from 6 335 km to 6 400 km.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from models.vehicle import ModelError

Array = NDArray[np.float64]

# the fixed-point inversion of ned_to_geodetic converges by a factor (s / R)**2 per step
_INVERSION_STEPS = 3


@dataclass(frozen=True)
class GeoOrigin:
    """The geodetic origin of a local NED frame.

    ``latitude_deg`` and ``longitude_deg`` on WGS 84 (deg); ``surface_altitude_m`` is the
    ellipsoidal height of the sea surface at the origin (m), from which depths are
    measured.  ``field`` names the request field in errors."""

    latitude_deg: float
    longitude_deg: float
    surface_altitude_m: float = 0.0
    field: str = "origin"

    def __post_init__(self) -> None:
        if not math.isfinite(self.latitude_deg) or not -90.0 < self.latitude_deg < 90.0:
            raise ModelError(
                f"{self.field}.latitude_deg",
                "must be a latitude strictly between -90 and 90 deg (north is undefined at a pole)",
            )
        if not math.isfinite(self.longitude_deg) or not -180.0 <= self.longitude_deg <= 180.0:
            raise ModelError(f"{self.field}.longitude_deg", "must be a longitude in [-180, 180]")
        if not math.isfinite(self.surface_altitude_m) or abs(self.surface_altitude_m) > 1e4:
            raise ModelError(f"{self.field}.surface_altitude_m", "must be finite, within 10 km")


def wrap_longitude_deg(longitude_deg: ArrayLike) -> Array:
    """Longitudes (deg) brought into ``[-180, 180)``."""
    return (np.asarray(longitude_deg, dtype=float) + 180.0) % 360.0 - 180.0


def geodetic_to_ned(
    latitude_deg: ArrayLike,
    longitude_deg: ArrayLike,
    depth_m: ArrayLike,
    origin: GeoOrigin,
) -> Array:
    """``(N, 3)`` local ``(north, east, depth)`` (m) of points given by latitude,
    longitude (deg, WGS 84) and depth below the sea surface (m)."""
    lat = np.atleast_1d(np.asarray(latitude_deg, dtype=float))
    lon = np.atleast_1d(np.asarray(longitude_deg, dtype=float))
    depth = np.broadcast_to(np.asarray(depth_m, dtype=float), lat.shape)
    north, east, _ = pymap3d.geodetic2ned(
        lat,
        lon,
        np.full(lat.shape, origin.surface_altitude_m),
        origin.latitude_deg,
        origin.longitude_deg,
        origin.surface_altitude_m,
    )
    return np.column_stack([np.asarray(north, float), np.asarray(east, float), depth])


def ned_to_geodetic(ned: ArrayLike, origin: GeoOrigin) -> Array:
    """``(N, 3)`` ``(latitude_deg, longitude_deg, depth_m)`` of local NED points
    ``(N, 3)`` (m; the third column is the depth, see the module docstring).

    The inverse of :func:`geodetic_to_ned`: the point of the sea surface whose tangent
    plane coordinates are ``(north, east)`` lies below the plane by the curvature drop,
    which is found by a fixed-point iteration (three steps reach well under a
    micrometre at 10 km)."""
    points = np.asarray(ned, dtype=float).reshape(-1, 3)
    north, east = points[:, 0], points[:, 1]
    h0 = origin.surface_altitude_m
    lat0, lon0 = origin.latitude_deg, origin.longitude_deg
    below = np.zeros(len(points))  # the sea surface below the tangent plane (m)
    for _ in range(_INVERSION_STEPS):
        lat, lon, _ = pymap3d.ned2geodetic(north, east, below, lat0, lon0, h0)
        _, _, below = pymap3d.geodetic2ned(lat, lon, np.full(len(points), h0), lat0, lon0, h0)
    lat, lon, _ = pymap3d.ned2geodetic(north, east, below, lat0, lon0, h0)
    return np.column_stack([np.asarray(lat, float), wrap_longitude_deg(lon), points[:, 2]])
