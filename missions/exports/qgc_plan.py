"""A QGroundControl ``.plan`` file of a route (``mission.plan``).

The keys are those QGroundControl's loader requires, read from its source
(``PlanMasterController::loadFromFile``, ``JsonHelper::validateExternalQGCJsonFile``,
``MissionController::_loadJsonMissionFileV2``, ``MissionItem::load``,
``GeoFenceController::load``, ``RallyPointController::load``):

- top level: ``fileType`` ``"Plan"``, ``version`` 1, ``groundStation`` (a string), and
  the objects ``mission``, ``geoFence`` and ``rallyPoints``;
- ``mission``: ``version`` 2, ``firmwareType`` (a number), ``plannedHomePosition``
  ``[lat, lon, alt]`` and ``items``; optional ``vehicleType``, ``cruiseSpeed``,
  ``hoverSpeed``, ``globalPlanAltitudeMode``;
- each item: ``type`` ``"SimpleItem"``, ``command``, ``frame``, ``params`` (7 numbers or
  null), ``autoContinue``; optional ``doJumpId``, ``Altitude``, ``AltitudeMode``,
  ``AMSLAltAboveTerrain``;
- ``geoFence``: ``version`` 2 (``circles``, ``polygons`` optional); ``rallyPoints``:
  ``version`` 2 and ``points``.

Waypoints are ``MAV_CMD_NAV_WAYPOINT`` (16) in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3):
params 5 and 6 the latitude and longitude (deg), param 7 the altitude relative to the
home position, which is the route's origin at the sea surface, so a depth ``d`` is the
altitude ``-d`` (ArduSub's convention).  Where the planned speed changes by more than
10 %, a ``MAV_CMD_DO_CHANGE_SPEED`` (178, ground speed) sets the mean planned speed of
the stretches that follow.  It follows the waypoint the leg starts from: ArduPilot and
PX4 run a DO command once the NAV command before it is reached, and QGroundControl's
``SpeedSection`` folds it into the item before it (``SimpleMissionItem``), so the
command after waypoint ``k`` is the speed of the leg from ``k`` to ``k + 1``.
Firmware ArduPilot (``MAV_AUTOPILOT_ARDUPILOTMEGA`` = 3),
vehicle ``MAV_TYPE_SUBMARINE`` (12).  In altitude mode the altitude above the sea floor
becomes a depth (``seafloor depth - altitude``): ArduSub holds depths.
"""

from __future__ import annotations

import math
from typing import Any

from missions.route import Route

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SUBMARINE = 12
ALTITUDE_MODE_RELATIVE = 1  # QGroundControlQmlGlobal::AltitudeModeRelative
SPEED_CHANGE = 0.10  # relative change of the planned speed that earns a speed command
ACCEPTANCE_RADIUS_M = 2.0


def _round(value: float, digits: int) -> float:
    return round(float(value), digits)


def mission_plan(route: Route) -> dict[str, Any]:
    """The ``.plan`` document (a dict to serialise as JSON)."""
    geo = route.geodetic
    items: list[dict[str, Any]] = []
    seq = 1
    commanded = math.nan
    for k, (lat, lon, depth) in enumerate(geo):
        altitude = -float(depth)
        items.append(
            {
                "type": "SimpleItem",
                "command": MAV_CMD_NAV_WAYPOINT,
                "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
                "params": [
                    0,
                    min(ACCEPTANCE_RADIUS_M, route.capture_radius_m),
                    0,
                    None,
                    _round(lat, 9),
                    _round(lon, 9),
                    _round(altitude, 3),
                ],
                "autoContinue": True,
                "doJumpId": seq,
                "Altitude": _round(altitude, 3),
                "AltitudeMode": ALTITUDE_MODE_RELATIVE,
                "AMSLAltAboveTerrain": None,
            }
        )
        seq += 1
        # the speed of the leg from this waypoint to the next goes *after* it: a DO
        # command belongs to the NAV item before it (ArduPilot and PX4 run it once that
        # waypoint is reached; QGC's SpeedSection folds it into the item before it), so
        # written before waypoint k it set the speed of the leg into k, one leg late
        speed = float(route.speed_mps[k + 1]) if k + 1 < len(geo) else math.nan
        if (
            math.isfinite(speed)
            and speed > 0
            and not (
                math.isfinite(commanded) and abs(speed - commanded) <= SPEED_CHANGE * commanded
            )
        ):
            items.append(
                {
                    "type": "SimpleItem",
                    "command": MAV_CMD_DO_CHANGE_SPEED,
                    "frame": MAV_FRAME_MISSION,
                    "params": [1, _round(speed, 3), -1, 0, 0, 0, 0],
                    "autoContinue": True,
                    "doJumpId": seq,
                }
            )
            seq += 1
            commanded = speed
    mean = route.mean_speed_mps
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": MAV_TYPE_SUBMARINE,
            "cruiseSpeed": _round(mean, 3),
            "hoverSpeed": _round(mean, 3),
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [
                route.origin.latitude_deg,
                route.origin.longitude_deg,
                0,
            ],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
