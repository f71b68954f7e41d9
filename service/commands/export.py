"""``auvplan export FORMAT request.json``: a plan, survey or refinement as a mission file.

FORMAT is a file name of :data:`missions.exports.formats.FORMATS` (``mission.plan``,
``moos-waypoints.bhv``, ``imc-plan.json``, ``path.kml``, ``path.geojson``,
``ros-path.yaml``) or its short name (``qgc``, ``moos``, ``imc``, ``kml``, ``geojson``,
``ros``).  The request is a route request (it has ``waypoints``), a survey request (it
has an ``area``), a refinement request (it has ``refine``) or a plan request; the file
goes to standard output.  A request without a geodetic origin (a plan, a refinement, a
local rectangle, a route of local waypoints without ``origin``) needs
``--latitude-deg`` and ``--longitude-deg``.

The helpers here also serve the HTTP routes (:mod:`service.routers.exports`).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from pydantic import BaseModel, ValidationError

from missions.exports.formats import FORMATS, ExportOptions
from missions.exports.moos_bhv import MOOS_GRIDS
from missions.route import DEFAULT_SPACING_M, Route
from service.commands.jsonio import EXIT_BAD_REQUEST, EXIT_OK
from service.errors import dotted_path
from service.schemas.survey import SurveyRequest
from service.usecases.convert import DomainError
from service.usecases.exports import export_format, geo_origin, route_of_result, survey_route

JSON = dict[str, Any]


# -- the CLI ---------------------------------------------------------------------


def _fail(field: str, reason: str) -> int:
    json.dump({"errors": [{"field": field, "reason": reason}]}, sys.stderr, indent=2)
    sys.stderr.write("\n")
    return EXIT_BAD_REQUEST


def _route(args: argparse.Namespace, body: JSON) -> Route:
    if "waypoints" in body:  # a route through waypoints
        from service.schemas.route import RouteRequest
        from service.usecases.route import route_waypoints_for_files

        return route_waypoints_for_files(
            RouteRequest.model_validate(body),
            latitude_deg=args.latitude_deg,
            longitude_deg=args.longitude_deg,
            surface_altitude_m=args.altitude_m,
            spacing_m=args.waypoint_spacing_m,
        )
    if "area" in body:
        request = SurveyRequest.model_validate(body)
        refined = None
        if request.refine_turns is not None:  # refined in-process, as the job would
            from service.usecases.survey import run_refined

            refined = run_refined(request).model_dump(mode="json")
        return survey_route(
            request,
            latitude_deg=args.latitude_deg,
            longitude_deg=args.longitude_deg,
            surface_altitude_m=args.altitude_m,
            spacing_m=args.waypoint_spacing_m,
            refined=refined,
        )
    from service.usecases.convert import PlantRequest, to_plant

    origin = geo_origin(args.latitude_deg, args.longitude_deg, args.altitude_m, field="option")
    response: BaseModel
    spec: PlantRequest
    if "refine" in body:
        from service.schemas.refinements import RefineRequest
        from service.usecases.refinement import run as run_refine

        refine = RefineRequest.model_validate(body)
        response, spec = run_refine(refine), refine
        name = "refinement"
    else:
        from service.schemas.plans import PlanRequest
        from service.usecases.plan import run as run_plan

        plan = PlanRequest.model_validate(body)
        response, spec = run_plan(plan), plan
        name = "plan"
    result = response.model_dump(mode="json")
    if result.get("status") == "unreachable":
        raise DomainError("goal", str(result.get("reason", "unreachable")))
    # a refinement names its controls' units (rpm and deg for physical actuators)
    units = result.get("input_units") or to_plant(spec).actuators.units
    return route_of_result(result, units, origin, args.waypoint_spacing_m, name)


def _handle(args: argparse.Namespace) -> int:
    try:
        fmt = export_format(args.format, "format")
    except DomainError as exc:
        return _fail(exc.field, exc.reason)
    try:
        if args.request == "-":
            text = sys.stdin.read()
        else:
            with open(args.request, encoding="utf-8") as handle:
                text = handle.read()
        body = json.loads(text)
    except OSError as exc:
        return _fail("request", f"cannot read: {exc.strerror}")
    except json.JSONDecodeError as exc:
        return _fail("request", f"not JSON: {exc}")
    if not isinstance(body, dict):
        return _fail("request", "must be a JSON object")
    try:
        route = _route(args, body)
    except ValidationError as exc:
        e = exc.errors()[0]
        return _fail(dotted_path(e["loc"]) or "request", e["msg"])
    except DomainError as exc:
        return _fail(exc.field, exc.reason)
    sys.stdout.write(fmt.render(route, ExportOptions(moos_grid=args.moos_grid)))
    return EXIT_OK


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "export",
        help="a plan, survey or refinement as a mission file (QGC, MOOS, IMC, KML, GeoJSON, ROS)",
    )
    parser.add_argument("format", help=f"one of {', '.join(FORMATS)} (or qgc, moos, imc, ...)")
    parser.add_argument(
        "request", nargs="?", default="-", help="JSON request file ('-' or omitted: stdin)"
    )
    parser.add_argument("--latitude-deg", type=float, default=None, help="origin of the NED frame")
    parser.add_argument("--longitude-deg", type=float, default=None, help="origin of the NED frame")
    parser.add_argument(
        "--altitude-m", type=float, default=0.0, help="ellipsoidal height of the sea surface (m)"
    )
    parser.add_argument(
        "--waypoint-spacing-m",
        type=float,
        default=DEFAULT_SPACING_M,
        help="largest distance between waypoints along the path (m)",
    )
    parser.add_argument(
        "--moos-grid",
        choices=MOOS_GRIDS,
        default="utm",
        help="moos-waypoints.bhv: the grid of its points, utm (default, MOOS-IvP's USE_UTM "
        "build) or local (the tangent plane at the origin)",
    )
    parser.set_defaults(handler=_handle)
