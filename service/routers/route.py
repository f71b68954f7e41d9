"""``POST /v1/missions/route``: a route through waypoints, and its mission files.

The route is planned at once (200), leg by leg, in a solver process under the
synchronous time limit (docs/routes.md: why not a job).  ``POST
/v1/exports/routes/{file}`` takes the same body and answers one of the waypoint files of
:data:`missions.exports.formats.FORMATS`; a route with local waypoints and no
``origin`` needs ``?latitude_deg=&longitude_deg=``.
"""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import Response

from missions.exports.formats import FORMATS, WaypointFormat
from missions.route import DEFAULT_SPACING_M
from service.commands.route import route_origin
from service.deps import MetricsDep, SettingsDep, SolvesDep
from service.errors import PROBLEM_RESPONSES
from service.responses import SafeJSONResponse
from service.routers.exports import (
    MoosGridQuery,
    OptionalLatitude,
    OptionalLongitude,
    Spacing,
    SurfaceAltitude,
    waypoint_content,
    waypoint_response,
)
from service.schemas.route import RouteRequest, RouteResponse

router = APIRouter(tags=["missions"], responses=PROBLEM_RESPONSES)

KIND = "route"


@router.post(
    "/v1/missions/route",
    response_model=RouteResponse,
    summary="A route through waypoints: each leg planned (trims and maneuvers on a physical "
    "set, kinematic motions on a reduced model) and flown in closed loop",
)
async def create_route(
    body: RouteRequest, solves: SolvesDep, settings: SettingsDep, metrics: MetricsDep
) -> Response:
    started = time.perf_counter()
    status = "failed"
    try:
        result = await solves.run(
            KIND, body.model_dump(mode="json"), timeout_s=settings.sync_time_limit_s
        )
        status = "planned" if result.get("planned") else "needs_refinement"
    finally:
        metrics.observe_solve(KIND, status, time.perf_counter() - started)
    return SafeJSONResponse(result)


def _route_export(fmt: WaypointFormat) -> None:
    async def export(
        body: RouteRequest,
        solves: SolvesDep,
        settings: SettingsDep,
        metrics: MetricsDep,
        latitude_deg: OptionalLatitude = None,
        longitude_deg: OptionalLongitude = None,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
        moos_grid: MoosGridQuery = "utm",
    ) -> Response:
        route_origin(body, latitude_deg, longitude_deg)  # a 422 before the route is planned
        started = time.perf_counter()
        status = "failed"
        try:
            out = await solves.run(
                KIND,
                body.model_dump(mode="json"),
                timeout_s=settings.sync_time_limit_s,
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
            metrics.observe_solve(KIND, status, time.perf_counter() - started)
        return waypoint_response(fmt, str(out["text"]))

    router.post(
        f"/v1/exports/routes/{fmt.file_name}",
        response_class=Response,
        summary=f"A route's waypoints as {fmt.file_name} ({fmt.tool}); body: a route request",
        responses=waypoint_content(fmt),
        name=f"route_{fmt.file_name}",
        tags=["exports"],
    )(export)


for _fmt in FORMATS.values():
    _route_export(_fmt)
