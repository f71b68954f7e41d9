"""The waypoint exports by file name: what the HTTP routes and the CLI serve.

Each entry is the file name that tools and scripts rely on, its media type and the
writer that renders a :class:`~missions.route.Route` as that file's text, with the
:class:`ExportOptions` a format reads (the MOOS grid; the others take none).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

from missions.exports.geojson_path import path_geojson
from missions.exports.imc_plan import imc_plan
from missions.exports.kml_path import path_kml
from missions.exports.moos_bhv import MoosGrid, waypoint_behaviour
from missions.exports.qgc_plan import mission_plan
from missions.exports.ros_path import ros_path
from missions.route import Route


@dataclass(frozen=True)
class ExportOptions:
    """What a writer may be told beside the route: ``moos_grid``, the local grid of the
    MOOS-IvP points (``utm``, MOOS's default build, or ``local``, the tangent plane)."""

    moos_grid: MoosGrid = "utm"


@dataclass(frozen=True)
class WaypointFormat:
    file_name: str
    media_type: str
    tool: str
    writer: Callable[[Route, ExportOptions], str]

    def render(self, route: Route, options: ExportOptions | None = None) -> str:
        """The file's text."""
        return self.writer(route, options or ExportOptions())


def _json(writer: Callable[[Route], object]) -> Callable[[Route, ExportOptions], str]:
    return lambda route, _: json.dumps(writer(route), indent=1, allow_nan=False) + "\n"


def _text(writer: Callable[[Route], str]) -> Callable[[Route, ExportOptions], str]:
    return lambda route, _: writer(route)


def _moos(route: Route, options: ExportOptions) -> str:
    return waypoint_behaviour(route, grid=options.moos_grid)


FORMATS: dict[str, WaypointFormat] = {
    f.file_name: f
    for f in (
        WaypointFormat("mission.plan", "application/json", "QGroundControl", _json(mission_plan)),
        WaypointFormat("moos-waypoints.bhv", "text/plain", "MOOS-IvP", _moos),
        WaypointFormat("imc-plan.json", "application/json", "IMC (Neptus, DUNE)", _json(imc_plan)),
        WaypointFormat(
            "path.kml", "application/vnd.google-earth.kml+xml", "Google Earth, GIS", _text(path_kml)
        ),
        WaypointFormat(
            "path.geojson", "application/geo+json", "GIS, web maps", _json(path_geojson)
        ),
        WaypointFormat(
            "ros-path.yaml", "application/yaml", "ROS 2 (nav_msgs/Path)", _text(ros_path)
        ),
    )
}

# short names the CLI also accepts
ALIASES = {
    "qgc": "mission.plan",
    "moos": "moos-waypoints.bhv",
    "imc": "imc-plan.json",
    "kml": "path.kml",
    "geojson": "path.geojson",
    "ros": "ros-path.yaml",
}


def waypoint_format(name: str) -> WaypointFormat:
    """The format of a file name or short name; ``KeyError`` if there is none."""
    return FORMATS[ALIASES.get(name, name)]
