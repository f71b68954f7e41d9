"""``POST /v1/decoupling``: decoupling families, candidate checks, controllability."""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import Response

from service.deps import MetricsDep, SettingsDep, SolvesDep
from service.errors import PROBLEM_RESPONSES
from service.responses import SafeJSONResponse
from service.schemas.decoupling import DecouplingRequest, DecouplingResponse

router = APIRouter(prefix="/v1/decoupling", tags=["analysis"], responses=PROBLEM_RESPONSES)


@router.post(
    "",
    response_model=DecouplingResponse,
    summary="Decoupling vector fields of an actuator set, and kinematic controllability",
)
async def decoupling(
    body: DecouplingRequest, solves: SolvesDep, settings: SettingsDep, metrics: MetricsDep
) -> Response:
    started = time.perf_counter()
    status = "failed"
    try:
        result = await solves.run(
            "decoupling", body.model_dump(mode="json"), timeout_s=settings.sync_time_limit_s
        )
        status = "succeeded"
    finally:
        metrics.observe_solve("decoupling", status, time.perf_counter() - started)
    return SafeJSONResponse(result)
