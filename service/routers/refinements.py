"""``/v1/refinements``: OCP refinements as asynchronous jobs.

``POST`` stores the job and answers ``202`` with its id and a ``Location``;
``GET /{id}`` reads ``state`` (queued, running, succeeded, failed, cancelled),
``result`` and ``error``; ``DELETE /{id}`` cancels; ``?wait=SECONDS`` on either
blocks until the job ends or the time passes (at most ``max_wait_s``).  A refinement
that ran but did not solve (infeasible, iteration or time limit) fails its job with
the reason in ``error`` and keeps the solver's last iterate in ``result``.
``GET /{id}/controls.csv``, ``gains.csv``, ``samples.csv``, ``figure.png`` and the mission files
(``mission.plan``, ``moos-waypoints.bhv``, ``imc-plan.json``, ``path.kml``,
``path.geojson``, ``ros-path.yaml``, with ``?latitude_deg=&longitude_deg=``) export a
finished result.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from missions.exports.csv_tables import controls_csv, gains_csv, samples_csv
from missions.exports.figure import figure_png
from missions.exports.formats import FORMATS, WaypointFormat
from missions.exports.table import TrajectoryTable
from missions.route import DEFAULT_SPACING_M, route_from_table
from models.vehicle import ModelError
from service.errors import PROBLEM_RESPONSES, Conflict, LimitExceeded
from service.jobs import Job
from service.routers.exports import (
    CSV,
    PNG,
    Latitude,
    Longitude,
    Spacing,
    SurfaceAltitude,
    content,
    waypoint_content,
    waypoint_response,
)
from service.routers.job_routes import BUSY, EXPORT, JobRoutes, Responses, link_name
from service.schemas.jobs import JobOut
from service.schemas.refinements import RefineRequest, RefineResponse
from service.settings import Settings, check_solve_limits
from service.usecases.convert import check_refine_options, to_plant
from service.usecases.exports import geo_origin

router = APIRouter(prefix="/v1/refinements", tags=["refinements"], responses=PROBLEM_RESPONSES)

RefinementJob = JobOut[RefineResponse]
KIND = "refinement"
JOBS = JobRoutes(
    router,
    KIND,
    path="",
    noun="refinement",
    title="refinement",
    names=("refinement", "refinements"),
    links="Refinement",
)

# OpenAPI links: the id in a 202 answer is the job_id of the job's own operations (client
# generators and stateful testers follow them).
_CREATED: Responses = {
    202: {
        "description": "the job, stored; ``Location`` and ``links.self`` name it",
        "links": JOBS.created_links(
            RefinementControlsCsv=JOBS.link("/controls.csv", "get", "the controls as CSV"),
            RefinementGainsCsv=JOBS.link("/gains.csv", "get", "the tracking gains as CSV"),
            RefinementSamplesCsv=JOBS.link("/samples.csv", "get", "the samples as CSV"),
            RefinementFigurePng=JOBS.link("/figure.png", "get", "a figure of the motion"),
            **{
                link_name("Refinement", fmt.file_name): JOBS.link(
                    f"/{fmt.file_name}", "get", f"the waypoints as {fmt.file_name} ({fmt.tool})"
                )
                for fmt in FORMATS.values()
            },
        ),
    }
}


def check_limits(request: RefineRequest, settings: Settings) -> None:
    options = request.refine
    check_refine_options(options)
    longest = check_solve_limits(options.intervals, options.horizon_s, settings, "body.refine")
    if longest is not None and request.sample_dt_s is not None:
        samples = longest / request.sample_dt_s
        if samples > settings.max_samples:
            raise LimitExceeded(
                f"{samples:.0f} samples (horizon / sample_dt_s) exceed the limit of "
                f"{settings.max_samples}",
                "body.sample_dt_s",
            )


def check_request(request: RefineRequest, settings: Settings) -> None:
    """What the job would refuse, refused now (422 naming the field): the service's
    limits, the vehicle and actuators, and a trim the plan cannot fly from."""
    check_limits(request, settings)
    to_plant(request)
    if request.refine.trim_rpm is not None:
        from service.usecases.refinement import check_trim

        check_trim(request)


JOBS.add_create(
    check_request,
    summary="Start a refinement job (202, Location); ?wait= blocks for a short solve",
    responses={**_CREATED, **BUSY},
)
JOBS.add_routes()


# -- exports of a finished result ----------------------------------------------


def _result_table(job: Job) -> TrajectoryTable:
    if job.result is None or "samples" not in job.result:
        raise Conflict(f"the job has no result to export ({job.state})", field="path.job_id")
    result: dict[str, Any] = job.result
    plant = to_plant(RefineRequest.model_validate(job.request))
    # the result's own units (rpm and deg for physical actuators); a result stored
    # before it carried them is in the actuator set's units
    units = result.get("input_units") or plant.actuators.units
    title = f"{plant.vehicle.name}: refinement ({result.get('status')})"
    return TrajectoryTable.from_result(result, units, title)


async def _table(job: Job) -> TrajectoryTable:
    return await run_in_threadpool(_result_table, job)


@JOBS.export(
    "controls.csv",
    summary="The refined controls against time, as CSV",
    responses={**EXPORT, **content(CSV, "t_s and one column per control")},
    name="refinement_controls_csv",
)
async def refinement_controls_csv(job: Job) -> Response:
    return Response(controls_csv(await _table(job)), media_type=CSV)


@JOBS.export(
    "gains.csv",
    summary="The refinement's tracking gains, as CSV",
    responses={
        **EXPORT,
        **content(CSV, "t_s, input, unit and the 12 gains on the error state"),
    },
    name="refinement_gains_csv",
)
async def refinement_gains_csv(job: Job) -> Response:
    table = await _table(job)
    if table.gains is None:
        # a file of headers only would look like a law without feedback
        request = RefineRequest.model_validate(job.request)
        why = (
            "it was submitted with tracking.include_gains false; submit it again without"
            if not request.tracking.include_gains
            else "no tracking feedback was designed for it (its notes say why)"
        )
        raise Conflict(f"the refinement's result holds no gains: {why}", field="path.job_id")
    return Response(gains_csv(table), media_type=CSV)


@JOBS.export(
    "samples.csv",
    summary="The refined trajectory's samples, as CSV",
    responses={**EXPORT, **content(CSV, "one row per sample")},
    name="refinement_samples_csv",
)
async def refinement_samples_csv(job: Job) -> Response:
    return Response(samples_csv(await _table(job)), media_type=CSV)


@JOBS.export(
    "figure.png",
    summary="A figure of the refined motion: path from above, from the side, controls",
    responses={**EXPORT, **content(PNG, "PNG image")},
    name="refinement_figure_png",
)
async def refinement_figure_png(job: Job) -> Response:
    return Response(await run_in_threadpool(figure_png, await _table(job)), media_type=PNG)


def _refinement_export(fmt: WaypointFormat) -> None:
    @JOBS.export(
        fmt.file_name,
        summary=f"The refined path's waypoints as {fmt.file_name} ({fmt.tool})",
        responses={**EXPORT, **waypoint_content(fmt)},
        name=f"refinement_{fmt.file_name}",
    )
    async def export(
        job: Job,
        latitude_deg: Latitude,
        longitude_deg: Longitude,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
    ) -> Response:
        table = await _table(job)
        origin = geo_origin(latitude_deg, longitude_deg, altitude_m)
        try:
            route = route_from_table(table, origin, spacing_m=waypoint_spacing_m, name="refinement")
        except ModelError as exc:
            raise exc.under("query") from exc
        return waypoint_response(fmt, fmt.render(route))


for _fmt in FORMATS.values():
    _refinement_export(_fmt)
