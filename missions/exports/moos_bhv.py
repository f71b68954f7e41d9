"""A MOOS-IvP behaviour file of a route (``moos-waypoints.bhv``).

``BHV_Waypoint`` takes ``points = x,y:x,y:...`` in metres of MOOS's local grid at the
``LatOrigin`` and ``LongOrigin`` of the community's ``.moos`` file; the block names
that origin and the grid in its header comment, and the two origin lines go into the
``.moos`` file unchanged.

**The grid.**  MOOS-IvP builds with ``USE_UTM ON`` by default, and its
``CMOOSGeodesy::LatLong2LocalUTM`` (the conversion ``pNodeReporter``, ``uSimMarine``
and the helm's geodesy use) is the UTM position minus the origin's UTM position, in the
UTM zone of the origin (``zone = floor((lon + 180) / 6) + 1``, WGS 84, no Norway or
Svalbard exceptions; ``MOOSGeodesy.cpp``).  So by default (``grid="utm"``) the points
are ``x = E - E0`` and ``y = N - N0``, the UTM easting and northing of each waypoint
(pyproj: PROJ's ``+proj=utm``) less the origin's.  UTM grid north is not true north
(the meridian convergence, about 1.3 deg near 42.35 N, 70.95 W in zone 19) and the grid
is scaled by 0.9996 to about 1.0010: the tangent-plane ``(east, north)`` of the plan, as
this file gave before, put a waypoint 1 km out 22.9 m from where a default MOOS build
flies it near 42.35 N, 70.95 W (19.3 m near 41.52 N, 70.67 W; measured against this
module's UTM).  ``grid="local"`` gives the tangent-plane ``(east, north)`` at the
origin, for a community that converts on a plane (not MOOS's own non-UTM
``LatLong2LocalGrid``, an approximation of its own).

``BHV_Waypoint`` steers in the horizontal only, so the depth goes into a
``BHV_ConstantDepth`` at the route's depth (the median of the waypoints' depths when
they differ, with the range in a comment); ``speed`` is the route's mean planned speed
(``BHV_Waypoint`` has one speed for all its points).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Literal

import numpy as np
import pyproj
from numpy.typing import NDArray

from missions.route import Route

MoosGrid = Literal["utm", "local"]
MOOS_GRIDS: tuple[MoosGrid, ...] = ("utm", "local")


def utm_zone(longitude_deg: float) -> int:
    """The UTM zone (1 to 60) of a longitude (deg), as MOOSGeodesy picks it: the six
    degree band, without the Norway and Svalbard exceptions."""
    return min(60, int(math.floor((longitude_deg + 180.0) / 6.0)) + 1)


@lru_cache(maxsize=64)
def _utm_transformer(zone: int, south: bool) -> pyproj.Transformer:
    # EPSG 326zz / 327zz: WGS 84 UTM zone zz north / south (false northing 10 000 km in
    # the south, which cancels in the difference to the origin)
    code = (32700 if south else 32600) + zone
    return pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{code}", always_xy=True)


def moos_utm_xy(
    latitude_deg: NDArray[np.float64],
    longitude_deg: NDArray[np.float64],
    origin_latitude_deg: float,
    origin_longitude_deg: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """MOOS's ``LatLong2LocalUTM``: ``(x, y, zone)``, ``x`` the UTM easting and ``y`` the
    northing (m) of each point less the origin's, in the origin's zone."""
    zone = utm_zone(origin_longitude_deg)
    transformer = _utm_transformer(zone, origin_latitude_deg < 0)
    e0, n0 = transformer.transform(origin_longitude_deg, origin_latitude_deg)
    e, n = transformer.transform(np.asarray(longitude_deg), np.asarray(latitude_deg))
    return np.asarray(e, float) - e0, np.asarray(n, float) - n0, zone


def _comment(text: str) -> str:
    return "\n".join(f"// {line}" for line in text.splitlines())


def waypoint_behaviour(
    route: Route, *, grid: MoosGrid = "utm", capture_radius_m: float | None = None
) -> str:
    """The behaviour blocks (text of a ``.bhv`` file); ``grid`` the local grid of the
    points (see the module docstring); ``capture_radius_m`` by default the route's own
    (the radius within which its waypoints were merged)."""
    if capture_radius_m is None:
        capture_radius_m = route.capture_radius_m
    north, east, depth = route.position_ned.T
    o = route.origin
    if grid == "utm":
        geo = route.geodetic
        x, y, zone = moos_utm_xy(geo[:, 0], geo[:, 1], o.latitude_deg, o.longitude_deg)
        hemisphere = "S" if o.latitude_deg < 0 else "N"
        grid_lines = [
            f"// grid: UTM zone {zone}{hemisphere} (WGS 84), the origin's zone: x = easting - "
            "origin's easting, y = northing - origin's northing (m)",
            "//   as MOOSGeodesy's LatLong2LocalUTM (MOOS-IvP built with USE_UTM ON, the default)",
        ]
    elif grid == "local":
        x, y = east, north
        grid_lines = [
            "// grid: local tangent plane at the origin: x east, y north (m); not UTM (a "
            "MOOS-IvP built with USE_UTM ON, the default, reads points as UTM offsets)",
        ]
    else:
        raise ValueError(f"unknown MOOS grid {grid!r}: one of {', '.join(MOOS_GRIDS)}")
    points = ":".join(f"{a:.2f},{b:.2f}" for a, b in zip(x, y, strict=True))
    speed = route.mean_speed_mps
    held = float(np.median(depth))
    lines = [
        f"// {route.name}: waypoints from auvplan",
        "// origin assumed (put these in the .moos file):",
        f"//   LatOrigin  = {o.latitude_deg:.9f}",
        f"//   LongOrigin = {o.longitude_deg:.9f}",
        *grid_lines,
        *(_comment(note) for note in route.notes),
    ]
    if float(np.ptp(depth)) > 1e-6:
        lines.append(
            f"// depth varies from {float(depth.min()):.2f} to {float(depth.max()):.2f} m; "
            f"BHV_ConstantDepth holds the median {held:.2f} m"
        )
    if route.altitude_m is not None:
        lines.append(
            "// the mission holds an altitude above the sea floor; the depth below is the "
            "sea floor depth less that altitude"
        )
    lines += [
        "",
        "Behavior = BHV_Waypoint",
        "{",
        "  name           = auvplan_waypoints",
        "  pwt            = 100",
        "  condition      = DEPLOY = true",
        "  endflag        = RETURN = true",
        f"  speed          = {speed:.3f}",
        f"  capture_radius = {capture_radius_m:g}",
        f"  slip_radius    = {4 * capture_radius_m:g}",
        "  repeat         = 0",
        f"  points         = {points}",
        "}",
        "",
        "Behavior = BHV_ConstantDepth",
        "{",
        "  name      = auvplan_depth",
        "  pwt       = 100",
        "  condition = DEPLOY = true",
        f"  depth     = {held:.2f}",
        "}",
        "",
    ]
    return "\n".join(lines)
