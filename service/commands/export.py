"""``auvplan export FORMAT request.json``: a plan, survey or refinement as a mission file.

FORMAT is a file name of :data:`missions.exports.formats.FORMATS` (``mission.plan``,
``moos-waypoints.bhv``, ``imc-plan.json``, ``path.kml``, ``path.geojson``,
``ros-path.yaml``) or its short name (``qgc``, ``moos``, ``imc``, ``kml``, ``geojson``,
``ros``).  The request is a survey request (it has an ``area``), a refinement request
(it has ``refine``) or a plan request; the file goes to standard output.  A request
without a geodetic origin (a plan, a refinement, a local rectangle) needs
``--latitude-deg`` and ``--longitude-deg``.

The helpers here also serve the HTTP routes (:mod:`service.routers.exports`).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from missions.exports.formats import FORMATS, ExportOptions, WaypointFormat, waypoint_format
from missions.exports.moos_bhv import MOOS_GRIDS
from missions.exports.table import TrajectoryTable
from missions.geodesy import GeoOrigin
from missions.route import (
    DEFAULT_SPACING_M,
    LegOverride,
    Route,
    route_from_survey,
    route_from_table,
)
from models.trajectory import Trajectory
from models.vehicle import ModelError
from service.adapter import DomainError
from service.commands.jsonio import EXIT_BAD_REQUEST, EXIT_OK
from service.errors import dotted_path
from service.schemas.survey import SurveyRequest

JSON = dict[str, Any]


def export_format(name: str, field: str = "path.file_name") -> WaypointFormat:
    try:
        return waypoint_format(name)
    except KeyError:
        raise DomainError(field, f"unknown export; one of {', '.join(FORMATS)}") from None


def geo_origin(
    latitude_deg: float | None,
    longitude_deg: float | None,
    surface_altitude_m: float = 0.0,
    *,
    field: str = "query",
) -> GeoOrigin:
    """The origin given by a caller (query parameters, CLI options)."""
    if latitude_deg is None or longitude_deg is None:
        raise DomainError(
            f"{field}.latitude_deg",
            "the request has no geodetic origin: give latitude_deg and longitude_deg",
        )
    try:
        return GeoOrigin(latitude_deg, longitude_deg, surface_altitude_m, field=field)
    except ModelError as exc:
        raise DomainError(exc.field, exc.reason) from exc


def route_of_result(
    result: JSON, units: list[str] | tuple[str, ...], origin: GeoOrigin, spacing_m: float, name: str
) -> Route:
    """The route of a plan or refinement response (its ``samples``)."""
    table = TrajectoryTable.from_result(result, list(units), name)
    try:
        return route_from_table(table, origin, spacing_m=spacing_m, name=name)
    except ModelError as exc:
        raise DomainError(
            "query.waypoint_spacing_m" if exc.field == "waypoint_spacing_m" else exc.field,
            exc.reason,
        ) from exc


def survey_origin(
    request: SurveyRequest,
    latitude_deg: float | None,
    longitude_deg: float | None,
    surface_altitude_m: float = 0.0,
) -> GeoOrigin | None:
    """The origin a caller gives for a survey's file: required for a local rectangle
    (it has none of its own), refused for an area in latitude and longitude.  Checked
    before the survey is planned, so that a missing origin is a 422 at once and not
    after the solve (schemathesis: 44 s)."""
    if request.area.kind == "local":
        return geo_origin(latitude_deg, longitude_deg, surface_altitude_m)
    if latitude_deg is not None or longitude_deg is not None:
        raise DomainError(
            "query.latitude_deg", "the survey area has its own origin (area.origin): leave it out"
        )
    return None


def survey_route(
    request: SurveyRequest,
    *,
    latitude_deg: float | None = None,
    longitude_deg: float | None = None,
    surface_altitude_m: float = 0.0,
    spacing_m: float = DEFAULT_SPACING_M,
    max_legs: int | None = None,
    refined: JSON | None = None,
) -> Route:
    """The route of a survey request; the origin is the area's, or the one given (a
    local rectangle has none of its own).  ``refined``, the result of the request's
    refined-survey job, puts its refined turns in place of the kinematic ones."""
    from service.commands.survey import build_survey

    given = survey_origin(request, latitude_deg, longitude_deg, surface_altitude_m)
    survey, _, own = build_survey(request, max_legs=max_legs)
    override = None if refined is None else leg_override(refined, len(survey.legs))
    origin = own if own is not None else given
    if origin is None:  # not reached: survey_origin requires one where the area has none
        raise DomainError("query.latitude_deg", "the request has no geodetic origin")
    try:
        return route_from_survey(survey, origin, spacing_m=spacing_m, override=override)
    except ModelError as exc:
        raise DomainError(
            "query.waypoint_spacing_m" if exc.field == "waypoint_spacing_m" else exc.field,
            exc.reason,
        ) from exc


def leg_override(result: JSON, legs: int) -> LegOverride:
    """The refined turns of a refined-survey job's result, for :func:`route_from_survey`
    (the survey planned again from the job's request: planning is deterministic, so its
    legs are the result's)."""
    out = result.get("legs") or []
    if len(out) != legs:
        raise DomainError("path.job_id", f"the job's result has {len(out)} legs, not {legs}")
    samples: dict[int, Trajectory] = {}
    for leg in out:
        s = leg.get("samples")
        if leg.get("status") == "refined" and s:
            samples[int(leg["index"])] = Trajectory(
                t_s=np.asarray(s["t_s"], dtype=float),
                position=np.asarray(s["position"], dtype=float).reshape(-1, 3),
                quaternion=np.asarray(s["quaternion"], dtype=float).reshape(-1, 4),
                velocity=np.asarray(s["velocity"], dtype=float).reshape(-1, 6),
                controls=np.asarray(s["controls"], dtype=float).reshape(len(s["t_s"]), -1),
            )
    return LegOverride(
        samples=samples,
        t_start_s=[float(leg["t_start_s"]) for leg in out],
        needs_refinement=tuple(int(i) for i in result.get("needs_refinement", [])),
    )


def render_survey_task(
    request: JSON, *, export: JSON, max_legs: int | None = None, refined: JSON | None = None
) -> JSON:
    """Solve-process entry: the survey as the file ``export["file_name"]`` (``refined``:
    with the refined turns of that job result)."""
    fmt = export_format(export["file_name"])
    route = survey_route(
        SurveyRequest.model_validate(request),
        latitude_deg=export.get("latitude_deg"),
        longitude_deg=export.get("longitude_deg"),
        surface_altitude_m=export.get("surface_altitude_m", 0.0),
        spacing_m=export.get("spacing_m", DEFAULT_SPACING_M),
        max_legs=max_legs,
        refined=refined,
    )
    options = ExportOptions(moos_grid=export.get("moos_grid", "utm"))
    return {"text": fmt.render(route, options), "media_type": fmt.media_type}


# -- the CLI ---------------------------------------------------------------------


def _fail(field: str, reason: str) -> int:
    json.dump({"errors": [{"field": field, "reason": reason}]}, sys.stderr, indent=2)
    sys.stderr.write("\n")
    return EXIT_BAD_REQUEST


def _route(args: argparse.Namespace, body: JSON) -> Route:
    if "area" in body:
        request = SurveyRequest.model_validate(body)
        refined = None
        if request.refine_turns is not None:  # refined in-process, as the job would
            from service.commands.survey import run_refined_survey

            refined = run_refined_survey(request).model_dump(mode="json")
        return survey_route(
            request,
            latitude_deg=args.latitude_deg,
            longitude_deg=args.longitude_deg,
            surface_altitude_m=args.altitude_m,
            spacing_m=args.waypoint_spacing_m,
            refined=refined,
        )
    from service.adapter import to_actuators, to_vehicle

    origin = geo_origin(args.latitude_deg, args.longitude_deg, args.altitude_m, field="option")
    response: BaseModel
    if "refine" in body:
        from service.commands.refine import run_refine
        from service.schemas.refinements import RefineRequest

        refine = RefineRequest.model_validate(body)
        response, vehicle_spec, actuator_spec = run_refine(refine), refine.vehicle, refine.actuators
        name = "refinement"
    else:
        from service.commands.plan import run_plan
        from service.schemas.plans import PlanRequest

        plan = PlanRequest.model_validate(body)
        response, vehicle_spec, actuator_spec = run_plan(plan), plan.vehicle, plan.actuators
        name = "plan"
    result = response.model_dump(mode="json")
    if result.get("status") == "unreachable":
        raise DomainError("goal", str(result.get("reason", "unreachable")))
    vehicle = to_vehicle(vehicle_spec)
    # a refinement names its controls' units (rpm and deg for physical actuators)
    units = result.get("input_units") or to_actuators(actuator_spec, vehicle).units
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
