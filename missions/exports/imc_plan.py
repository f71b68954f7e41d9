"""An IMC plan of a route as JSON (``imc-plan.json``).

One ``PlanSpecification`` whose single ``PlanManeuver`` holds a ``FollowPath``, with
IMC's message and field names (the JSON shape of DUNE's ``Message::toJSON``: each
message an object with its ``abbrev`` and its fields; enumerations as their numeric
values; angles in radians as IMC defines them):

- ``FollowPath``: ``lat``, ``lon`` (rad) the reference point, the route's origin;
  ``z`` and ``z_units`` (1 ``DEPTH`` or 2 ``ALTITUDE``, m) the first waypoint's;
  ``speed`` and ``speed_units`` (0 ``METERS_PS``) the mean planned speed; ``timeout``
  (s, uint16) twice the planned duration, at most 65 535; ``points`` a list of
  ``PathPoint`` with ``x`` north, ``y`` east (m) of the reference and ``z`` the offset
  (m) from ``z`` along the z units' axis (deeper or higher);
- ``PlanSpecification``: ``plan_id``, ``description`` (the route's notes),
  ``vnamespace``, ``variables``, ``start_man_id``, ``maneuvers``, ``transitions``,
  ``start_actions``, ``end_actions``.
"""

from __future__ import annotations

import math
from typing import Any

from missions.route import Route

Z_UNITS = {"depth": 1, "altitude": 2}  # IMC ZUnits: NONE 0, DEPTH 1, ALTITUDE 2, HEIGHT 3
SPEED_UNITS_METERS_PS = 0
UINT16_MAX = 65_535


def imc_plan(route: Route, *, plan_id: str = "auvplan") -> dict[str, Any]:
    """The ``PlanSpecification`` (a dict to serialise as JSON)."""
    north, east, depth = route.position_ned.T
    if route.altitude_m is not None:
        z = [float(a) for a in route.altitude_m]
    else:
        z = [float(d) for d in depth]
    points = [
        {
            "abbrev": "PathPoint",
            "x": round(float(x), 3),
            "y": round(float(y), 3),
            "z": round(zk - z[0], 3),
        }
        for x, y, zk in zip(north, east, z, strict=True)
    ]
    timeout = math.ceil(2 * route.duration_s) + 60
    notes = list(route.notes)
    if timeout > UINT16_MAX:
        notes.append(
            f"FollowPath's timeout is a uint16: {UINT16_MAX} s, less than twice the planned "
            f"{route.duration_s:.0f} s; split the plan or raise the vehicle's own timeout"
        )
    follow = {
        "abbrev": "FollowPath",
        "timeout": min(UINT16_MAX, timeout),
        "lat": math.radians(route.origin.latitude_deg),
        "lon": math.radians(route.origin.longitude_deg),
        "z": round(z[0], 3),
        "z_units": Z_UNITS[route.z_mode],
        "speed": round(route.mean_speed_mps, 3),
        "speed_units": SPEED_UNITS_METERS_PS,
        "points": points,
        "custom": "",
    }
    return {
        "abbrev": "PlanSpecification",
        "plan_id": plan_id,
        "description": "; ".join(notes),
        "vnamespace": "",
        "variables": [],
        "start_man_id": "1",
        "maneuvers": [
            {
                "abbrev": "PlanManeuver",
                "maneuver_id": "1",
                "data": follow,
                "start_actions": [],
                "end_actions": [],
            }
        ],
        "transitions": [],
        "start_actions": [],
        "end_actions": [],
    }
