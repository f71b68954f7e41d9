"""``POST /v1/decoupling``: decoupling families, candidate checks, controllability."""

from __future__ import annotations

import time

from fastapi import APIRouter

from service.adapter import run_decoupling
from service.deps import MetricsDep
from service.errors import PROBLEM_RESPONSES
from service.schemas.decoupling import DecouplingRequest, DecouplingResponse

router = APIRouter(prefix="/v1/decoupling", tags=["analysis"], responses=PROBLEM_RESPONSES)


@router.post(
    "",
    response_model=DecouplingResponse,
    summary="Decoupling vector fields of an actuator set, and kinematic controllability",
)
def decoupling(request: DecouplingRequest, metrics: MetricsDep) -> DecouplingResponse:
    started = time.perf_counter()
    status = "failed"
    try:
        response = run_decoupling(request)
        status = "succeeded"
        return response
    finally:
        metrics.observe_solve("decoupling", status, time.perf_counter() - started)
