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

from typing import Any

from fastapi import APIRouter
from fastapi.responses import Response

from missions.exports.formats import FORMATS, WaypointFormat
from models.physical_actuators import PhysicalActuatorSet
from service.deps import JobsDep, OwnerDep, ServicesDep, SettingsDep
from service.errors import PROBLEM_RESPONSES, Conflict
from service.jobs import Job
from service.responses import SafeJSONResponse
from service.routers.exports import SurveyFileQueryDep, survey_file, waypoint_content
from service.routers.job_routes import BUSY, EXPORT, JobRoutes, Wait, link_name
from service.schemas.jobs import JobOut
from service.schemas.route import RouteRequest, RouteResponse
from service.schemas.survey import SurveyRequest, SurveyResponse
from service.settings import Settings, check_solve_limits
from service.solve import solve
from service.usecases.convert import constant_fields, to_plant
from service.usecases.survey import survey_lanes, turn_options

router = APIRouter(prefix="/v1/missions", tags=["missions"], responses=PROBLEM_RESPONSES)

KIND = "refined_survey"
SurveyJob = JobOut[SurveyResponse]
JOBS = JobRoutes(
    router,
    KIND,
    path="/survey/jobs",
    noun="survey",
    title="refined-survey",
    names=("survey_job", "survey_jobs"),
    links="SurveyJob",
    result_note="result (the survey)",
)

# 200: the survey; 202: a refined survey's job, with OpenAPI links from its id to the
# job's own operations (as for refinements).
_RESPONSES: dict[int | str, dict[str, Any]] = {
    202: {
        "model": SurveyJob,
        "description": "with refine_turns: the job, stored; ``Location`` and ``links.self`` "
        "name it",
        "links": JOBS.created_links(
            **{
                link_name("SurveyJob", fmt.file_name): JOBS.link(
                    f"/{fmt.file_name}", "get", f"the waypoints as {fmt.file_name} ({fmt.tool})"
                )
                for fmt in FORMATS.values()
            },
        ),
    },
    **BUSY,
}


def check_refined_survey(body: SurveyRequest, settings: Settings) -> None:
    """What a refined survey's job would refuse, refused now (422 naming the field):
    the options, the service's limits, the vehicle and the lanes."""
    spec = body.refine_turns
    assert spec is not None
    turn_options(body)
    check_solve_limits(spec.intervals, spec.horizon_s, settings, "body.refine_turns")
    plant = to_plant(body)
    if not isinstance(plant.actuators, PhysicalActuatorSet):  # a physical set is as it is
        constant_fields(plant.actuators, plant.vehicle)
    survey_lanes(body, max_legs=settings.max_survey_legs)


def _survey_outcome(survey: SurveyResponse) -> str:
    return "exact" if survey.exact else "needs_refinement"


@router.post(
    "/survey",
    response_model=SurveyResponse,
    summary="A lawnmower survey: kinematic transects and turns, legs to refine flagged "
    "(with refine_turns: a job refining every turn, 202)",
    responses=_RESPONSES,
)
async def create_survey(
    body: SurveyRequest,
    services: ServicesDep,
    jobs: JobsDep,
    settings: SettingsDep,
    owner: OwnerDep,
    wait: Wait = 0.0,
) -> Response:
    if body.refine_turns is not None:
        return await JOBS.submit(body, jobs, settings, owner, wait, check_refined_survey)
    survey = await solve(
        services,
        "survey",
        SurveyResponse,
        body,
        outcome=_survey_outcome,
        max_legs=settings.max_survey_legs,
    )
    return SafeJSONResponse(survey.json)


def _route_outcome(route: RouteResponse) -> str:
    return "planned" if route.planned else "needs_refinement"


@router.post(
    "/route",
    response_model=RouteResponse,
    summary="A route through waypoints: each leg planned (trims and maneuvers on a physical "
    "set, kinematic motions on a reduced model) and flown in closed loop",
)
async def create_route(body: RouteRequest, services: ServicesDep) -> Response:
    # synchronous: a leg costs 0.1 to 0.4 s warm, and the schema bounds the waypoints so
    # that a route stays within sync_time_limit_s (docs/routes.md)
    route = await solve(services, "route", RouteResponse, body, outcome=_route_outcome)
    return SafeJSONResponse(route.json)


JOBS.add_routes()


def _survey_job_export(fmt: WaypointFormat) -> None:
    @JOBS.export(
        fmt.file_name,
        summary=f"A finished refined survey's waypoints as {fmt.file_name} ({fmt.tool})",
        responses={**EXPORT, **waypoint_content(fmt)},
        name=f"survey_job_{fmt.file_name}",
    )
    async def export(job: Job, services: ServicesDep, query: SurveyFileQueryDep) -> Response:
        if job.result is None or "legs" not in job.result:
            raise Conflict(f"the job has no result to export ({job.state})", field="path.job_id")
        request = dict(job.request)
        request.pop("refine_turns", None)  # the kinematic survey, planned again
        return await survey_file(services, fmt, request, query, refined=job.result)


for _fmt in FORMATS.values():
    _survey_job_export(_fmt)
