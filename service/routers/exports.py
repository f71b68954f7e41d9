"""Exports of a plan (and of a finished refinement): CSV, PNG figure, GeoJSON.

``POST /v1/exports/plans/{controls.csv, samples.csv, figure.png, path.geojson}`` take
the same body as ``POST /v1/plans`` and answer the plan in that format;
``GET /v1/refinements/{id}/{...}`` (in :mod:`service.routers.refinements`) do the
same for a finished refinement.  GeoJSON needs the geodetic origin of the NED frame.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from missions.exports.csv_tables import controls_csv, samples_csv
from missions.exports.figure import figure_png
from missions.exports.geojson_path import path_geojson
from missions.exports.table import TrajectoryTable
from service.adapter import to_actuators, to_vehicle
from service.deps import MetricsDep, PlanCacheDep, SettingsDep, SolvesDep
from service.errors import PROBLEM_RESPONSES
from service.responses import SafeJSONResponse
from service.routers.plans import compute_plan, unreachable
from service.schemas.plans import PlanRequest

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


@router.post(
    "/plans/path.geojson",
    response_class=Response,
    summary="A plan's path as GeoJSON (WGS 84), given the geodetic origin of the NED frame",
    responses=content(GEOJSON, "FeatureCollection: the path, its start and its goal"),
)
async def plan_path_geojson(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    latitude_deg: Latitude,
    longitude_deg: Longitude,
    cache: PlanCacheDep,
    altitude_m: Altitude = 0.0,
) -> Response:
    table = await _plan_table(body, http_request, solves, settings, metrics, cache)
    if isinstance(table, Response):
        return table
    doc = path_geojson(table, latitude_deg, longitude_deg, altitude_m)
    return SafeJSONResponse(doc, media_type=GEOJSON)
