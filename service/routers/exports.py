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

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, NamedTuple

from fastapi import APIRouter, Depends, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from missions.exports.csv_tables import controls_csv, gains_csv, samples_csv
from missions.exports.figure import figure_png
from missions.exports.formats import FORMATS, ExportOptions, WaypointFormat
from missions.exports.moos_bhv import MoosGrid
from missions.exports.table import TrajectoryTable
from missions.route import DEFAULT_SPACING_M
from service.deps import Services, ServicesDep
from service.errors import PROBLEM_RESPONSES
from service.registry import FileResponse
from service.routers.plans import compute_plan, unreachable
from service.schemas.plans import PlanRequest
from service.schemas.route import RouteRequest
from service.schemas.survey import SurveyRequest
from service.solve import solve
from service.usecases.convert import DomainError, to_plant
from service.usecases.exports import geo_origin, route_of_result, survey_origin
from service.usecases.route import route_origin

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
    body: PlanRequest, http_request: Request, services: Services
) -> TrajectoryTable | Response:
    """The plan's table, or the 422 problem of a plan that is not ``planned``."""
    plan = await compute_plan(body, services)
    if plan.model.status != "planned":
        return unreachable(http_request, plan)
    plant = to_plant(body)
    title = f"{plant.vehicle.name}: kinematic plan"
    return TrajectoryTable.from_result(plan.json, plant.actuators.units, title)


def _filename(name: str) -> dict[str, str]:
    return {"content-disposition": f'inline; filename="{name}"'}


class _PlanFile(NamedTuple):
    """One of a plan's tables or figures: its path under ``/v1/exports/plans/``, the
    route's name, summary and 200 answer, the file name it is served as, and how it is
    written (in a thread: a figure takes a second)."""

    path: str
    name: str
    summary: str
    media_type: str
    description: str
    file_name: str
    render: Callable[[TrajectoryTable], str | bytes]


_PLAN_FILES = (
    _PlanFile(
        "controls.csv",
        "plan_controls_csv",
        "A plan's controls against time, as CSV",
        CSV,
        "t_s and one column per control (name_unit)",
        "controls.csv",
        controls_csv,
    ),
    _PlanFile(
        "gains.csv",
        "plan_gains_csv",
        "A plan's tracking gains, as CSV",
        CSV,
        "t_s, input, unit and the 12 gains on the error state (input units per error unit); "
        "a row's gain holds until the next row's t_s; the gains are made whatever "
        "tracking.include_gains says",
        "gains.csv",
        gains_csv,
    ),
    _PlanFile(
        "samples.csv",
        "plan_samples_csv",
        "A plan's samples (time, pose, Euler angles, velocity, controls), as CSV",
        CSV,
        "one row per sample",
        "samples.csv",
        samples_csv,
    ),
    _PlanFile(
        "figure.png",
        "plan_figure_png",
        "A figure of a plan: path from above and from the side, each control in time",
        PNG,
        "PNG image",
        "plan.png",
        figure_png,
    ),
)


def _plan_file(spec: _PlanFile) -> None:
    async def export(body: PlanRequest, http_request: Request, services: ServicesDep) -> Response:
        if spec.render is gains_csv:
            # the file is the request for the gains: made with them whatever the body's
            # tracking.include_gains says (false gave a file of headers only)
            tracking = body.tracking.model_copy(update={"include_gains": True})
            body = body.model_copy(update={"tracking": tracking})
        table = await _plan_table(body, http_request, services)
        if isinstance(table, Response):
            return table
        data = await run_in_threadpool(spec.render, table)
        return Response(data, media_type=spec.media_type, headers=_filename(spec.file_name))

    router.post(
        f"/plans/{spec.path}",
        response_class=Response,
        summary=spec.summary,
        responses=content(spec.media_type, spec.description),
        name=spec.name,
    )(export)


for _file in _PLAN_FILES:
    _plan_file(_file)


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


@dataclass(frozen=True)
class SurveyFileQuery:
    """The query of a survey's mission file: the origin of a local rectangle's NED
    frame (deg; an area in latitude and longitude has its own), the sea surface's
    ellipsoidal height there (m), the largest spacing of the waypoints (m) and MOOS's
    grid."""

    latitude_deg: OptionalLatitude = None
    longitude_deg: OptionalLongitude = None
    altitude_m: SurfaceAltitude = 0.0
    waypoint_spacing_m: Spacing = DEFAULT_SPACING_M
    moos_grid: MoosGridQuery = "utm"

    def export(self, fmt: WaypointFormat) -> dict[str, Any]:
        """The solver process's ``export`` option: the file and this query."""
        return {
            "file_name": fmt.file_name,
            "latitude_deg": self.latitude_deg,
            "longitude_deg": self.longitude_deg,
            "surface_altitude_m": self.altitude_m,
            "spacing_m": self.waypoint_spacing_m,
            "moos_grid": self.moos_grid,
        }


SurveyFileQueryDep = Annotated[SurveyFileQuery, Depends()]


async def survey_file(
    services: Services,
    fmt: WaypointFormat,
    request: SurveyRequest | dict[str, Any],
    query: SurveyFileQuery,
    refined: dict[str, Any] | None = None,
) -> Response:
    """The survey of ``request`` as the mission file ``fmt``, planned in a solver
    process (``refined``: with the refined turns of that refined-survey job result); its
    metric is the survey's (``exported``)."""
    out = await solve(
        services,
        "survey_export",
        FileResponse,
        request,
        outcome=lambda _: "exported",
        metric="survey",
        max_legs=services.settings.max_survey_legs,
        export=query.export(fmt),
        refined=refined,
    )
    return waypoint_response(fmt, out.model.text)


def _plan_export(fmt: WaypointFormat) -> None:
    async def export(
        body: PlanRequest,
        http_request: Request,
        services: ServicesDep,
        latitude_deg: Latitude,
        longitude_deg: Longitude,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
        moos_grid: MoosGridQuery = "utm",
    ) -> Response:
        plan = await compute_plan(body, services)
        if plan.model.status == "unreachable":  # an unflyable plan's path is still a path
            return unreachable(http_request, plan)
        units = to_plant(body).actuators.units
        origin = geo_origin(latitude_deg, longitude_deg, altitude_m)
        route = route_of_result(plan.json, units, origin, waypoint_spacing_m, "plan")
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
        body: SurveyRequest, services: ServicesDep, query: SurveyFileQueryDep
    ) -> Response:
        if body.refine_turns is not None:
            raise DomainError(
                "body.refine_turns",
                "a survey with refined turns runs as a job: POST /v1/missions/survey, then GET "
                f"/v1/missions/survey/jobs/{{id}}/{fmt.file_name} once it has ended",
            )
        survey_origin(body, query.latitude_deg, query.longitude_deg, query.altitude_m)
        return await survey_file(services, fmt, body, query)

    router.post(
        f"/surveys/{fmt.file_name}",
        response_class=Response,
        summary=f"A survey's waypoints as {fmt.file_name} ({fmt.tool}); body: a survey request",
        responses=waypoint_content(fmt),
        name=f"survey_{fmt.file_name}",
    )(export)


def _route_export(fmt: WaypointFormat) -> None:
    async def export(
        body: RouteRequest, services: ServicesDep, query: SurveyFileQueryDep
    ) -> Response:
        route_origin(body, query.latitude_deg, query.longitude_deg)  # before the route is planned
        out = await solve(
            services,
            "route_export",
            FileResponse,
            body,
            outcome=lambda _: "exported",
            metric="route",
            export=query.export(fmt),
        )
        return waypoint_response(fmt, out.model.text)

    router.post(
        f"/routes/{fmt.file_name}",
        response_class=Response,
        summary=f"A route's waypoints as {fmt.file_name} ({fmt.tool}); body: a route request "
        "(?latitude_deg=&longitude_deg= only for local waypoints without an origin)",
        responses=waypoint_content(fmt),
        name=f"route_{fmt.file_name}",
    )(export)


for _fmt in FORMATS.values():
    _plan_export(_fmt)
    _survey_export(_fmt)
    _route_export(_fmt)
