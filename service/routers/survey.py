"""``POST /v1/missions/survey``: a lawnmower survey plan (transects and turns)."""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import Response

from service.deps import MetricsDep, SettingsDep, SolvesDep
from service.errors import PROBLEM_RESPONSES
from service.responses import SafeJSONResponse
from service.schemas.survey import SurveyRequest, SurveyResponse

router = APIRouter(prefix="/v1/missions", tags=["missions"], responses=PROBLEM_RESPONSES)


@router.post(
    "/survey",
    response_model=SurveyResponse,
    summary="A lawnmower survey: kinematic transects and turns, legs to refine flagged",
)
async def create_survey(
    body: SurveyRequest, solves: SolvesDep, settings: SettingsDep, metrics: MetricsDep
) -> Response:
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
