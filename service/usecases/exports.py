"""The exports' use-case: a plan, survey or refinement as a mission file.

The CLI's ``auvplan export FORMAT request.json`` (:mod:`service.commands.export`) and
the HTTP routes (:mod:`service.routers.exports`) share these helpers.  A format is a
file name of :data:`missions.exports.formats.FORMATS` (``mission.plan``,
``moos-waypoints.bhv``, ``imc-plan.json``, ``path.kml``, ``path.geojson``,
``ros-path.yaml``) or its short name (``qgc``, ``moos``, ``imc``, ``kml``, ``geojson``,
``ros``).  A request without a geodetic origin (a plan, a refinement, a local
rectangle) needs one given (``latitude_deg``, ``longitude_deg``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from missions.exports.formats import FORMATS, ExportOptions, WaypointFormat, waypoint_format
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
from service.registry import FileResponse
from service.schemas.survey import SurveyRequest
from service.usecases.convert import DomainError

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
    return GeoOrigin(latitude_deg, longitude_deg, surface_altitude_m, field=field)


def _spacing_named(exc: ModelError) -> ModelError:
    """A route's error, its spacing named as the query's parameter (the caller's)."""
    return exc.under("query") if exc.field == "waypoint_spacing_m" else exc


def route_of_result(
    result: JSON, units: list[str] | tuple[str, ...], origin: GeoOrigin, spacing_m: float, name: str
) -> Route:
    """The route of a plan or refinement response (its ``samples``)."""
    table = TrajectoryTable.from_result(result, list(units), name)
    try:
        return route_from_table(table, origin, spacing_m=spacing_m, name=name)
    except ModelError as exc:
        raise _spacing_named(exc) from exc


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
    from service.usecases.survey import build_survey

    given = survey_origin(request, latitude_deg, longitude_deg, surface_altitude_m)
    survey, _, own = build_survey(request, max_legs=max_legs)
    override = None if refined is None else leg_override(refined, len(survey.legs))
    origin = own if own is not None else given
    if origin is None:  # not reached: survey_origin requires one where the area has none
        raise DomainError("query.latitude_deg", "the request has no geodetic origin")
    try:
        return route_from_survey(survey, origin, spacing_m=spacing_m, override=override)
    except ModelError as exc:
        raise _spacing_named(exc) from exc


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


def run_survey_file(
    request: SurveyRequest,
    *,
    export: JSON,
    max_legs: int | None = None,
    refined: JSON | None = None,
) -> FileResponse:
    """The survey as the file ``export["file_name"]`` (the kind ``survey_export``),
    the waypoints ``export["spacing_m"]`` apart at most, at the origin ``export`` gives
    (``latitude_deg``, ``longitude_deg``, ``surface_altitude_m``) or the area's;
    ``refined``: with the refined turns of that refined-survey job result."""
    fmt = export_format(export["file_name"])
    route = survey_route(
        request,
        latitude_deg=export.get("latitude_deg"),
        longitude_deg=export.get("longitude_deg"),
        surface_altitude_m=export.get("surface_altitude_m", 0.0),
        spacing_m=export.get("spacing_m", DEFAULT_SPACING_M),
        max_legs=max_legs,
        refined=refined,
    )
    options = ExportOptions(moos_grid=export.get("moos_grid", "utm"))
    return FileResponse(text=fmt.render(route, options), media_type=fmt.media_type)
