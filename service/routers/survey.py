"""``POST /v1/missions/survey``: a lawnmower survey plan (transects and turns).

Without ``refine_turns`` the survey is planned at once (200).  With it, every
turn-around is refined by the OCP, tracked and flown in closed loop: that takes a solve
per distinct turn, so the survey becomes a job like a refinement: ``202`` with the job's
``Location`` (``/v1/missions/survey/jobs/{id}``), whose ``GET`` reads ``state``,
``result`` (the survey response, refined turns in place) and ``error``; ``DELETE``
cancels; ``?wait=SECONDS`` blocks.  ``GET /v1/missions/survey/jobs/{id}/{file}`` gives
the finished survey's mission files (``mission.plan``, ``moos-waypoints.bhv``, ...), the
refined turns in place of the kinematic ones.
"""

from __future__ import annotations

import time
from typing import Annotated, Any

from fastapi import APIRouter, Path, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from missions.exports.formats import FORMATS, WaypointFormat
from missions.route import DEFAULT_SPACING_M
from service.auth import check_quota, visible
from service.commands.survey import survey_lanes, turn_options
from service.deps import JobsDep, MetricsDep, OwnerDep, SettingsDep, SolvesDep
from service.errors import (
    NOT_FOUND_RESPONSES,
    PROBLEM_RESPONSES,
    Conflict,
    LimitExceeded,
    NotFound,
)
from service.jobs import Job, JobBackend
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
from service.routers.refinements import _BUSY, _CONFLICT, job_json
from service.schemas.jobs import JobOut, JobState, JobSummary
from service.schemas.survey import SurveyRequest, SurveyResponse
from service.settings import Settings

router = APIRouter(prefix="/v1/missions", tags=["missions"], responses=PROBLEM_RESPONSES)

KIND = "refined_survey"
JOBS = "/v1/missions/survey/jobs"
SurveyJob = JobOut[SurveyResponse]

Wait = Annotated[
    float,
    Query(ge=0, le=3600, description="block up to this many seconds for the job to end"),
]
JobId = Annotated[str, Path(max_length=64, description="the job's id")]


def _link(path: str, method: str, description: str) -> dict[str, Any]:
    pointer = JOBS + "/{job_id}" + path
    return {
        "operationRef": "#/paths/" + pointer.replace("~", "~0").replace("/", "~1") + "/" + method,
        "parameters": {"job_id": "$response.body#/id"},
        "description": description,
    }


def _export_link_name(fmt: WaypointFormat) -> str:
    return "SurveyJob" + "".join(c for c in fmt.file_name.title() if c.isalnum())


# 200: the survey; 202: a refined survey's job, with OpenAPI links from its id to the
# job's own operations (as for refinements).
_RESPONSES: dict[int | str, dict[str, Any]] = {
    202: {
        "model": SurveyJob,
        "description": "with refine_turns: the job, stored; ``Location`` and ``links.self`` "
        "name it",
        "links": {
            "GetSurveyJob": _link("", "get", "read the job's state, result and error"),
            "CancelSurveyJob": _link("", "delete", "cancel the job"),
            **{
                _export_link_name(fmt): _link(
                    f"/{fmt.file_name}", "get", f"the waypoints as {fmt.file_name} ({fmt.tool})"
                )
                for fmt in FORMATS.values()
            },
        },
    },
    **_BUSY,
}


def job_url(job_id: str) -> str:
    return f"{JOBS}/{job_id}"


def job_response(job: Job, status_code: int = 200, **headers: str) -> Response:
    return SafeJSONResponse(
        job_json(job, job_url(job.id)), status_code=status_code, headers=headers or None
    )


def check_refined_survey(body: SurveyRequest, settings: Settings) -> None:
    """What a refined survey's job would refuse, refused now (422 naming the field):
    the options, the service's limits, the vehicle and the lanes."""
    spec = body.refine_turns
    assert spec is not None
    turn_options(body)
    if spec.intervals > settings.max_intervals:
        raise LimitExceeded(
            f"{spec.intervals} intervals exceed the limit of {settings.max_intervals}",
            "body.refine_turns.intervals",
        )
    horizon = spec.horizon_s
    longest = max(horizon) if isinstance(horizon, list) else horizon
    if longest is not None and longest > settings.max_horizon_s:
        raise LimitExceeded(
            f"a horizon of {longest:g} s exceeds the limit of {settings.max_horizon_s:g} s",
            "body.refine_turns.horizon_s",
        )
    from models.physical_actuators import PhysicalActuatorSet
    from service.adapter import constant_fields, to_actuators, to_vehicle

    vehicle = to_vehicle(body.vehicle)
    chosen = to_actuators(body.actuators, vehicle)
    if not isinstance(chosen, PhysicalActuatorSet):  # a physical set is planned as it is
        constant_fields(chosen, vehicle)
    survey_lanes(body, max_legs=settings.max_survey_legs)


@router.post(
    "/survey",
    response_model=SurveyResponse,
    summary="A lawnmower survey: kinematic transects and turns, legs to refine flagged "
    "(with refine_turns: a job refining every turn, 202)",
    responses=_RESPONSES,
)
async def create_survey(
    body: SurveyRequest,
    solves: SolvesDep,
    jobs: JobsDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    owner: OwnerDep,
    wait: Wait = 0.0,
) -> Response:
    if body.refine_turns is not None:
        return await _submit(body, jobs, settings, owner, wait)
    started = time.perf_counter()
    status = "failed"
    try:
        result = await solves.run(
            "survey",
            body.model_dump(mode="json"),
            timeout_s=settings.sync_time_limit_s,
            max_legs=settings.max_survey_legs,
        )
        status = "exact" if result.get("exact") else "needs_refinement"
    finally:
        metrics.observe_solve("survey", status, time.perf_counter() - started)
    return SafeJSONResponse(result)


async def _submit(
    body: SurveyRequest, jobs: JobBackend, settings: Settings, owner: str | None, wait: float
) -> Response:
    await run_in_threadpool(check_refined_survey, body, settings)
    await run_in_threadpool(check_quota, jobs, settings, owner)
    job = await run_in_threadpool(jobs.submit, KIND, body.model_dump(mode="json"), owner)
    if wait > 0:
        job = await jobs.wait(job.id, min(wait, settings.max_wait_s)) or job
    return job_response(job, 202, location=job_url(job.id))


def _job(jobs: JobBackend, job_id: str, owner: str | None) -> Job:
    """The survey job ``job_id`` if ``owner`` may see it (another key's: not found)."""
    job = jobs.get(job_id)
    if job is None or job.kind != KIND or not visible(job, owner):
        raise NotFound(f"no survey job {job_id!r}", field="path.job_id")
    return job


@router.get(
    "/survey/jobs",
    response_model=list[JobSummary],
    summary="The latest refined-survey jobs, newest first (without their results)",
)
async def list_survey_jobs(
    jobs: JobsDep,
    owner: OwnerDep,
    state: Annotated[JobState | None, Query(description="only jobs in this state")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> Response:
    found = await run_in_threadpool(jobs.list, KIND, state, limit, owner)
    out = []
    for job in found:
        full = job_json(job, job_url(job.id))
        out.append({key: full[key] for key in JobSummary.model_fields})
    return SafeJSONResponse(out)


@router.get(
    "/survey/jobs/{job_id}",
    response_model=SurveyJob,
    summary="A refined-survey job: state, result (the survey), error",
    responses=NOT_FOUND_RESPONSES,
)
async def get_survey_job(
    job_id: JobId, jobs: JobsDep, settings: SettingsDep, owner: OwnerDep, wait: Wait = 0.0
) -> Response:
    job = await run_in_threadpool(_job, jobs, job_id, owner)
    if wait > 0 and not job.finished:
        job = await jobs.wait(job.id, min(wait, settings.max_wait_s)) or job
    return job_response(job)


@router.delete(
    "/survey/jobs/{job_id}",
    response_model=SurveyJob,
    summary="Cancel a queued or running refined-survey job",
    responses={**NOT_FOUND_RESPONSES, **_CONFLICT},
)
async def cancel_survey_job(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
    job = await run_in_threadpool(_job, jobs, job_id, owner)
    if job.finished:
        raise Conflict(f"the job has already ended ({job.state})", field="path.job_id")
    cancelled = await run_in_threadpool(jobs.cancel, job.id)
    return job_response(cancelled or job)


def _survey_job_export(fmt: WaypointFormat) -> None:
    async def export(
        job_id: JobId,
        jobs: JobsDep,
        owner: OwnerDep,
        solves: SolvesDep,
        settings: SettingsDep,
        metrics: MetricsDep,
        latitude_deg: OptionalLatitude = None,
        longitude_deg: OptionalLongitude = None,
        altitude_m: SurfaceAltitude = 0.0,
        waypoint_spacing_m: Spacing = DEFAULT_SPACING_M,
        moos_grid: MoosGridQuery = "utm",
    ) -> Response:
        job = await run_in_threadpool(_job, jobs, job_id, owner)
        if job.result is None or "legs" not in job.result:
            raise Conflict(f"the job has no result to export ({job.state})", field="path.job_id")
        request = dict(job.request)
        request.pop("refine_turns", None)  # the kinematic survey, planned again
        started = time.perf_counter()
        status = "failed"
        try:
            out = await solves.run(
                "survey",
                request,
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
                refined=job.result,
            )
            status = "exported"
        finally:
            metrics.observe_solve("survey", status, time.perf_counter() - started)
        return waypoint_response(fmt, str(out["text"]))

    router.get(
        f"/survey/jobs/{{job_id}}/{fmt.file_name}",
        response_class=Response,
        summary=f"A finished refined survey's waypoints as {fmt.file_name} ({fmt.tool})",
        responses={**NOT_FOUND_RESPONSES, **_CONFLICT, **waypoint_content(fmt)},
        name=f"survey_job_{fmt.file_name}",
    )(export)


for _fmt in FORMATS.values():
    _survey_job_export(_fmt)
