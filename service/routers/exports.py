"""Exports of plans, surveys (and finished refinements): CSV, PNG, mission files.

``POST /v1/exports/plans/{controls.csv, gains.csv, samples.csv, figure.png}`` take the
same body as ``POST /v1/plans`` and answer the plan in that format.  The mission files of
:data:`missions.exports.formats.FORMATS` (``mission.plan``, ``moos-waypoints.bhv``,
``imc-plan.json``, ``path.kml``, ``path.geojson``, ``ros-path.yaml``) are served under
``/v1/exports/plans/`` (body: a plan request; ``?latitude_deg=&longitude_deg=`` give
the geodetic origin of its NED frame) and ``/v1/exports/surveys/`` (body: a survey
request; the origin is the area's, or the query's for a local rectangle), with
``?waypoint_spacing_m=``.  ``GET /v1/refinements/{id}/{...}`` (in
:mod:`service.routers.refinements`) serve a finished refinement.  The writers are in
:mod:`missions.exports`; this module only routes.
"""

from __future__ import annotations

import time
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from missions.exports.csv_tables import controls_csv, gains_csv, samples_csv
from missions.exports.figure import figure_png
from missions.exports.formats import FORMATS, ExportOptions, WaypointFormat
from missions.exports.moos_bhv import MoosGrid
from missions.exports.table import TrajectoryTable
from missions.route import DEFAULT_SPACING_M
from service.adapter import DomainError, to_actuators, to_vehicle
from service.commands.export import geo_origin, route_of_result, survey_origin
from service.deps import MetricsDep, PlanCacheDep, SettingsDep, SolvesDep
from service.errors import PROBLEM_RESPONSES
from service.routers.plans import compute_plan, unreachable
from service.schemas.plans import PlanRequest
from service.schemas.survey import SurveyRequest

router = APIRouter(prefix="/v1/exports", tags=["exports"], responses=PROBLEM_RESPONSES)

CSV = "text/csv"
PNG = "image/png"
GEOJSON = "application/geo+json"


def content(media_type: str, description: str) -> dict[int | str, dict[str, Any]]:
    schema: dict[str, Any] = {"type": "string"}
    if media_type == PNG:
        schema["format"] = "binary"
    if media_type == GEOJSON:
        schema = {"type": "object"}
    return {200: {"description": description, "content": {media_type: {"schema": schema}}}}


Latitude = Annotated[float, Query(ge=-90, le=90, description="origin of the NED frame (deg)")]
Longitude = Annotated[float, Query(ge=-180, le=180, description="origin of the NED frame (deg)")]
Altitude = Annotated[
    float, Query(ge=-11000, le=9000, description="altitude of the origin on WGS 84 (m)")
]


async def _plan_table(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> TrajectoryTable | Response:
    result = await compute_plan(body, solves, settings, metrics, cache)
    if result.get("status") in ("unreachable", "unflyable"):
        return unreachable(http_request, result)
    vehicle = to_vehicle(body.vehicle)
    units = to_actuators(body.actuators, vehicle).units
    return TrajectoryTable.from_result(result, units, f"{vehicle.name}: kinematic plan")


def _filename(name: str) -> dict[str, str]:
    return {"content-disposition": f'inline; filename="{name}"'}


@router.post(
    "/plans/controls.csv",
    response_class=Response,
    summary="A plan's controls against time, as CSV",
    responses=content(CSV, "t_s and one column per control (name_unit)"),
)
async def plan_controls_csv(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> Response:
    table = await _plan_table(body, http_request, solves, settings, metrics, cache)
    if isinstance(table, Response):
        return table
    return Response(controls_csv(table), media_type=CSV, headers=_filename("controls.csv"))


@router.post(
    "/plans/gains.csv",
    response_class=Response,
    summary="A plan's tracking gains, as CSV",
    responses=content(
        CSV,
        "t_s, input, unit and the 12 gains on the error state (input units per error unit); "
        "a row's gain holds until the next row's t_s; the gains are made whatever "
        "tracking.include_gains says",
    ),
)
async def plan_gains_csv(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> Response:
    # the file is the request for the gains: made with them whatever the body's
    # tracking.include_gains says (false gave a file of headers only)
    tracking = body.tracking.model_copy(update={"include_gains": True})
    body = body.model_copy(update={"tracking": tracking})
    table = await _plan_table(body, http_request, solves, settings, metrics, cache)
    if isinstance(table, Response):
        return table
    return Response(gains_csv(table), media_type=CSV, headers=_filename("gains.csv"))


@router.post(
    "/plans/samples.csv",
    response_class=Response,
    summary="A plan's samples (time, pose, Euler angles, velocity, controls), as CSV",
    responses=content(CSV, "one row per sample"),
)
async def plan_samples_csv(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> Response:
    table = await _plan_table(body, http_request, solves, settings, metrics, cache)
    if isinstance(table, Response):
        return table
    return Response(samples_csv(table), media_type=CSV, headers=_filename("samples.csv"))


@router.post(
    "/plans/figure.png",
    response_class=Response,
    summary="A figure of a plan: path from above and from the side, each control in time",
    responses=content(PNG, "PNG image"),
)
async def plan_figure_png(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> Response:
    table = await _plan_table(body, http_request, solves, settings, metrics, cache)
    if isinstance(table, Response):
        return table
    png = await run_in_threadpool(figure_png, table)
    return Response(png, media_type=PNG, headers=_filename("plan.png"))


Spacing = Annotated[
    float,
    Query(gt=0, le=10_000, description="largest distance between waypoints along the path (m)"),
]
SurfaceAltitude = Annotated[
    float,
    Query(
        ge=-1000,
        le=1000,
        description="ellipsoidal height of the sea surface at the origin (m; default 0)",
    ),
]
OptionalLatitude = Annotated[
    float | None, Query(ge=-90, le=90, description="origin of a local rectangle's NED frame")
]
OptionalLongitude = Annotated[
    float | None, Query(ge=-180, le=180, description="origin of a local rectangle's NED frame")
]


MoosGridQuery = Annotated[
    MoosGrid,
    Query(
        description="moos-waypoints.bhv only: the grid of its points, 'utm' (default: UTM "
        "offsets from the origin in its zone, as MOOS-IvP's default USE_UTM build converts) "
        "or 'local' (the tangent plane at the origin); the other files ignore it",
    ),
]


def waypoint_content(fmt: WaypointFormat) -> dict[int | str, dict[str, Any]]:
    structured = "json" in fmt.media_type or "yaml" in fmt.media_type
    schema: dict[str, Any] = {"type": "object"} if structured else {"type": "string"}
    return {
        200: {
            "description": f"{fmt.file_name} for {fmt.tool} (docs/missions.md)",
            "content": {fmt.media_type: {"schema": schema}},
        }
    }


def waypoint_response(fmt: WaypointFormat, text: str) -> Response:
    return Response(text, media_type=fmt.media_type, headers=_filename(fmt.file_name))


def _plan_export(fmt: WaypointFormat) -> None:
    async def export(
        body: PlanRequest,
        http_request: Request,
        solves: SolvesDep,
        settings: SettingsDep,
        metrics: MetricsDep,
        cache: PlanCacheDep,
        latitude_deg: Latitude,
        longitude_deg: Longitude,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
        moos_grid: MoosGridQuery = "utm",
    ) -> Response:
        result = await compute_plan(body, solves, settings, metrics, cache)
        if result.get("status") == "unreachable":
            return unreachable(http_request, result)
        vehicle = to_vehicle(body.vehicle)
        units = to_actuators(body.actuators, vehicle).units
        origin = geo_origin(latitude_deg, longitude_deg, altitude_m)
        route = route_of_result(result, units, origin, waypoint_spacing_m, "plan")
        return waypoint_response(fmt, fmt.render(route, ExportOptions(moos_grid=moos_grid)))

    router.post(
        f"/plans/{fmt.file_name}",
        response_class=Response,
        summary=f"A plan's waypoints as {fmt.file_name} ({fmt.tool})",
        responses=waypoint_content(fmt),
        name=f"plan_{fmt.file_name}",
    )(export)


def _survey_export(fmt: WaypointFormat) -> None:
    async def export(
        body: SurveyRequest,
        solves: SolvesDep,
        settings: SettingsDep,
        metrics: MetricsDep,
        latitude_deg: OptionalLatitude = None,
        longitude_deg: OptionalLongitude = None,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
        moos_grid: MoosGridQuery = "utm",
    ) -> Response:
        if body.refine_turns is not None:
            raise DomainError(
                "body.refine_turns",
                "a survey with refined turns runs as a job: POST /v1/missions/survey, then GET "
                f"/v1/missions/survey/jobs/{{id}}/{fmt.file_name} once it has ended",
            )
        survey_origin(body, latitude_deg, longitude_deg, altitude_m)
        started = time.perf_counter()
        status = "failed"
        try:
            out = await solves.run(
                "survey",
                body.model_dump(mode="json"),
                timeout_s=settings.sync_time_limit_s,
                max_legs=settings.max_survey_legs,
                export={
                    "file_name": fmt.file_name,
                    "latitude_deg": latitude_deg,
                    "longitude_deg": longitude_deg,
                    "surface_altitude_m": altitude_m,
                    "spacing_m": waypoint_spacing_m,
                    "moos_grid": moos_grid,
                },
            )
            status = "exported"
        finally:
            metrics.observe_solve("survey", status, time.perf_counter() - started)
        return waypoint_response(fmt, str(out["text"]))

    router.post(
        f"/surveys/{fmt.file_name}",
        response_class=Response,
        summary=f"A survey's waypoints as {fmt.file_name} ({fmt.tool}); body: a survey request",
        responses=waypoint_content(fmt),
        name=f"survey_{fmt.file_name}",
    )(export)


for _fmt in FORMATS.values():
    _plan_export(_fmt)
    _survey_export(_fmt)
