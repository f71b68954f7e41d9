"""A MOOS-IvP behaviour file of a route (``moos-waypoints.bhv``).

``BHV_Waypoint`` takes ``points = x,y:x,y:...`` in metres east (x) and north (y) of
the ``LatOrigin`` and ``LongOrigin`` of the community's ``.moos`` file; the block says
which origin it assumes, and those two lines go into the ``.moos`` file unchanged.
The points are the route's local coordinates on the tangent plane at that origin.
MOOSGeodesy's own conversion (``LatLong2LocalUTM``) works on the UTM grid, whose scale
factor (0.9996 on the central meridian to about 1.0010 at a zone's edge) stretches
distances by up to 0.1 %: 10 m over 10 km.  ``BHV_Waypoint`` steers in the horizontal
only, so the depth goes into a ``BHV_ConstantDepth`` at the route's depth (the median
of the waypoints' depths when they differ, with the range in a comment).
"""

from __future__ import annotations

import numpy as np

from missions.route import Route


def _comment(text: str) -> str:
    return "\n".join(f"// {line}" for line in text.splitlines())


def waypoint_behaviour(route: Route, *, capture_radius_m: float = 3.0) -> str:
    """The behaviour blocks (text of a ``.bhv`` file)."""
    north, east, depth = route.position_ned.T
    points = ":".join(f"{x:.2f},{y:.2f}" for x, y in zip(east, north, strict=True))
    speed = route.mean_speed_mps
    held = float(np.median(depth))
    lines = [
        f"// {route.name}: waypoints from auvplan",
        "// origin assumed (put these in the .moos file):",
        f"//   LatOrigin  = {route.origin.latitude_deg:.9f}",
        f"//   LongOrigin = {route.origin.longitude_deg:.9f}",
        "// points: x east, y north (m) of that origin",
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
