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

from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Path, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from missions.exports.csv_tables import controls_csv, gains_csv, samples_csv
from missions.exports.figure import figure_png
from missions.exports.formats import FORMATS, WaypointFormat
from missions.exports.table import TrajectoryTable
from missions.route import DEFAULT_SPACING_M, route_from_table
from models.vehicle import ModelError
from service.adapter import DomainError, check_refine_options, to_actuators, to_vehicle
from service.auth import check_quota, visible
from service.commands.export import geo_origin
from service.deps import JobsDep, OwnerDep, SettingsDep
from service.errors import (
    NOT_FOUND_RESPONSES,
    PROBLEM_RESPONSES,
    Conflict,
    LimitExceeded,
    NotFound,
    Problem,
)
from service.jobs import Job, JobBackend
from service.responses import SafeJSONResponse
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
from service.schemas.jobs import JobError, JobOut, JobState, JobSummary, job_fields
from service.schemas.refinements import RefineRequest, RefineResponse
from service.settings import Settings

router = APIRouter(prefix="/v1/refinements", tags=["refinements"], responses=PROBLEM_RESPONSES)

RefinementJob = JobOut[RefineResponse]
KIND = "refinement"

Wait = Annotated[
    float,
    Query(ge=0, le=3600, description="block up to this many seconds for the job to end"),
]
JobId = Annotated[str, Path(max_length=64, description="the job's id")]

_PROBLEM_CONTENT: dict[str, Any] = {
    "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
}
_CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {
        "model": Problem,
        "description": "the job is not in a state for this",
        "content": _PROBLEM_CONTENT,
    }
}
_BUSY: dict[int | str, dict[str, Any]] = {
    429: {"model": Problem, "description": "too many jobs queued", "content": _PROBLEM_CONTENT},
    503: {"model": Problem, "description": "job store not running", "content": _PROBLEM_CONTENT},
}


def _link(path: str, method: str, description: str) -> dict[str, Any]:
    pointer = "/v1/refinements/{job_id}" + path
    return {
        "operationRef": "#/paths/" + pointer.replace("~", "~0").replace("/", "~1") + "/" + method,
        "parameters": {"job_id": "$response.body#/id"},
        "description": description,
    }


# OpenAPI links: the id in a 202 answer is the job_id of the job's own operations (client
# generators and stateful testers follow them).
_CREATED: dict[int | str, dict[str, Any]] = {
    202: {
        "description": "the job, stored; ``Location`` and ``links.self`` name it",
        "links": {
            "GetRefinement": _link("", "get", "read the job's state, result and error"),
            "CancelRefinement": _link("", "delete", "cancel the job"),
            "RefinementControlsCsv": _link("/controls.csv", "get", "the controls as CSV"),
            "RefinementGainsCsv": _link("/gains.csv", "get", "the tracking gains as CSV"),
            "RefinementSamplesCsv": _link("/samples.csv", "get", "the samples as CSV"),
            "RefinementFigurePng": _link("/figure.png", "get", "a figure of the motion"),
            **{
                f"Refinement{''.join(c for c in fmt.file_name.title() if c.isalnum())}": _link(
                    f"/{fmt.file_name}", "get", f"the waypoints as {fmt.file_name} ({fmt.tool})"
                )
                for fmt in FORMATS.values()
            },
        },
    }
}


def check_limits(request: RefineRequest, settings: Settings) -> None:
    options = request.refine
    check_refine_options(options)
    if options.intervals > settings.max_intervals:
        raise LimitExceeded(
            f"{options.intervals} intervals exceed the limit of {settings.max_intervals}",
            "body.refine.intervals",
        )
    horizon = options.horizon_s
    longest = max(horizon) if isinstance(horizon, list) else horizon
    if longest is not None and longest > settings.max_horizon_s:
        raise LimitExceeded(
            f"a horizon of {longest:g} s exceeds the limit of {settings.max_horizon_s:g} s",
            "body.refine.horizon_s",
        )
    if longest is not None and request.sample_dt_s is not None:
        samples = longest / request.sample_dt_s
        if samples > settings.max_samples:
            raise LimitExceeded(
                f"{samples:.0f} samples (horizon / sample_dt_s) exceed the limit of "
                f"{settings.max_samples}",
                "body.sample_dt_s",
            )


def job_url(job_id: str) -> str:
    return f"/v1/refinements/{job_id}"


def job_json(job: Job, url: str | None = None) -> dict[str, Any]:
    """The job resource as JSON (``result`` as stored); ``url``: its own, when it is not
    a refinement's."""
    fields = job_fields(job, url or job_url(job.id))
    for key in ("created_at", "started_at", "finished_at"):
        value = fields[key]
        fields[key] = value.isoformat() if isinstance(value, datetime) else None
    error = fields["error"]
    fields["error"] = error.model_dump() if isinstance(error, JobError) else None
    return fields


def job_response(job: Job, status_code: int = 200, **headers: str) -> Response:
    return SafeJSONResponse(job_json(job), status_code=status_code, headers=headers or None)


def _job(jobs: JobBackend, job_id: str, owner: str | None) -> Job:
    """The refinement job ``job_id`` if ``owner`` may see it (another key's job is
    not found, as one that does not exist: its id says nothing)."""
    job = jobs.get(job_id)
    if job is None or job.kind != KIND or not visible(job, owner):
        raise NotFound(f"no refinement job {job_id!r}", field="path.job_id")
    return job


@router.post(
    "",
    status_code=202,
    response_model=RefinementJob,
    summary="Start a refinement job (202, Location); ?wait= blocks for a short solve",
    responses={**_CREATED, **_BUSY},
)
async def create_refinement(
    body: RefineRequest, jobs: JobsDep, settings: SettingsDep, owner: OwnerDep, wait: Wait = 0.0
) -> Response:
    check_limits(body, settings)
    # The request is checked now, not in the job: a bad vehicle is a 422 here.
    vehicle = to_vehicle(body.vehicle)
    to_actuators(body.actuators, vehicle)
    if body.refine.trim_rpm is not None:  # and a trim the plan cannot fly from
        from service.commands.refine import check_trim

        await run_in_threadpool(check_trim, body)
    await run_in_threadpool(check_quota, jobs, settings, owner)
    job = await run_in_threadpool(jobs.submit, KIND, body.model_dump(mode="json"), owner)
    if wait > 0:
        job = await jobs.wait(job.id, min(wait, settings.max_wait_s)) or job
    return job_response(job, 202, location=job_url(job.id))


@router.get(
    "",
    response_model=list[JobSummary],
    summary="The latest refinement jobs, newest first (without their results)",
)
async def list_refinements(
    jobs: JobsDep,
    owner: OwnerDep,
    state: Annotated[JobState | None, Query(description="only jobs in this state")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> Response:
    found = await run_in_threadpool(jobs.list, KIND, state, limit, owner)
    out = []
    for job in found:
        full = job_json(job)
        out.append({key: full[key] for key in JobSummary.model_fields})
    return SafeJSONResponse(out)


@router.get(
    "/{job_id}",
    response_model=RefinementJob,
    summary="A refinement job: state, result, error",
    responses=NOT_FOUND_RESPONSES,
)
async def get_refinement(
    job_id: JobId, jobs: JobsDep, settings: SettingsDep, owner: OwnerDep, wait: Wait = 0.0
) -> Response:
    job = await run_in_threadpool(_job, jobs, job_id, owner)
    if wait > 0 and not job.finished:
        job = await jobs.wait(job.id, min(wait, settings.max_wait_s)) or job
    return job_response(job)


@router.delete(
    "/{job_id}",
    response_model=RefinementJob,
    summary="Cancel a queued or running refinement job",
    responses={**NOT_FOUND_RESPONSES, **_CONFLICT},
)
async def cancel_refinement(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
    job = await run_in_threadpool(_job, jobs, job_id, owner)
    if job.finished:
        raise Conflict(f"the job has already ended ({job.state})", field="path.job_id")
    cancelled = await run_in_threadpool(jobs.cancel, job.id)
    return job_response(cancelled or job)


# -- exports of a finished result ----------------------------------------------


def _result_table(job: Job) -> TrajectoryTable:
    if job.result is None or "samples" not in job.result:
        raise Conflict(f"the job has no result to export ({job.state})", field="path.job_id")
    result: dict[str, Any] = job.result
    request = RefineRequest.model_validate(job.request)
    vehicle = to_vehicle(request.vehicle)
    # the result's own units (rpm and deg for physical actuators); a result stored
    # before it carried them is in the actuator set's units
    units = result.get("input_units") or to_actuators(request.actuators, vehicle).units
    title = f"{vehicle.name}: refinement ({result.get('status')})"
    return TrajectoryTable.from_result(result, units, title)


async def _finished_table(jobs: JobBackend, job_id: str, owner: str | None) -> TrajectoryTable:
    job = await run_in_threadpool(_job, jobs, job_id, owner)
    return await run_in_threadpool(_result_table, job)


_EXPORT: dict[int | str, dict[str, Any]] = {**NOT_FOUND_RESPONSES, **_CONFLICT}


@router.get(
    "/{job_id}/controls.csv",
    response_class=Response,
    summary="The refined controls against time, as CSV",
    responses={**_EXPORT, **content(CSV, "t_s and one column per control")},
)
async def refinement_controls_csv(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
    table = await _finished_table(jobs, job_id, owner)
    return Response(controls_csv(table), media_type=CSV)


@router.get(
    "/{job_id}/gains.csv",
    response_class=Response,
    summary="The refinement's tracking gains, as CSV",
    responses={
        **_EXPORT,
        **content(CSV, "t_s, input, unit and the 12 gains on the error state"),
    },
)
async def refinement_gains_csv(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
    job = await run_in_threadpool(_job, jobs, job_id, owner)
    table = await run_in_threadpool(_result_table, job)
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


@router.get(
    "/{job_id}/samples.csv",
    response_class=Response,
    summary="The refined trajectory's samples, as CSV",
    responses={**_EXPORT, **content(CSV, "one row per sample")},
)
async def refinement_samples_csv(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
    table = await _finished_table(jobs, job_id, owner)
    return Response(samples_csv(table), media_type=CSV)


@router.get(
    "/{job_id}/figure.png",
    response_class=Response,
    summary="A figure of the refined motion: path from above, from the side, controls",
    responses={**_EXPORT, **content(PNG, "PNG image")},
)
async def refinement_figure_png(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
    table = await _finished_table(jobs, job_id, owner)
    return Response(await run_in_threadpool(figure_png, table), media_type=PNG)


def _refinement_export(fmt: WaypointFormat) -> None:
    async def export(
        job_id: JobId,
        jobs: JobsDep,
        owner: OwnerDep,
        latitude_deg: Latitude,
        longitude_deg: Longitude,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
    ) -> Response:
        table = await _finished_table(jobs, job_id, owner)
        origin = geo_origin(latitude_deg, longitude_deg, altitude_m)
        try:
            route = route_from_table(table, origin, spacing_m=waypoint_spacing_m, name="refinement")
        except ModelError as exc:
            raise DomainError(f"query.{exc.field}", exc.reason) from exc
        return waypoint_response(fmt, fmt.render(route))

    router.get(
        f"/{{job_id}}/{fmt.file_name}",
        response_class=Response,
        summary=f"The refined path's waypoints as {fmt.file_name} ({fmt.tool})",
        responses={**_EXPORT, **waypoint_content(fmt)},
        name=f"refinement_{fmt.file_name}",
    )(export)


for _fmt in FORMATS.values():
    _refinement_export(_fmt)
