"""GeoJSON (RFC 7946) of a route (``path.geojson``).

Positions are ``[longitude, latitude]`` on WGS 84 (deg), with no third coordinate: RFC
7946 reads a third one as a height above the ellipsoid, which a depth is not.  The
vertical lives in the properties of the path, one value per vertex:

- ``depths_m``: depth below the sea surface (m, positive down);
- ``altitudes_m``: altitude above the sea floor (m), in altitude mode only;
- ``times_s``: planned time of passage (s from the start), ``speeds_mps``: mean planned
  speed of the stretch leading to the vertex;

and ``z_mode`` (``depth`` or ``altitude``), ``origin`` (``[lon, lat]`` of the local
frame), ``duration_s`` and ``notes`` (what a waypoint follower loses).  Start and end
are ``Point`` features with ``depth_m``.
"""

from __future__ import annotations

from typing import Any

from missions.route import Route


def path_geojson(route: Route) -> dict[str, Any]:
    """A FeatureCollection: the path (LineString) and its start and end."""
    geo = route.geodetic
    line = [[round(float(lon), 9), round(float(lat), 9)] for lat, lon, _ in geo]
    depths = [round(float(d), 3) for d in geo[:, 2]]
    properties: dict[str, Any] = {
        "name": route.name,
        "z_mode": route.z_mode,
        "depths_m": depths,
        "times_s": [round(float(t), 3) for t in route.t_s],
        "speeds_mps": [round(float(s), 4) for s in route.speed_mps],
        "duration_s": route.duration_s,
        "origin": [route.origin.longitude_deg, route.origin.latitude_deg],
        "notes": list(route.notes),
    }
    if route.altitude_m is not None:
        properties["altitudes_m"] = [round(float(a), 3) for a in route.altitude_m]
    return {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": line},
                "properties": properties,
            },
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": line[0]},
                "properties": {"name": "start", "t_s": float(route.t_s[0]), "depth_m": depths[0]},
            },
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": line[-1]},
                "properties": {"name": "end", "t_s": float(route.t_s[-1]), "depth_m": depths[-1]},
            },
        ],
    }
