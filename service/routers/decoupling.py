"""``POST /v1/decoupling``: decoupling families, candidate checks, controllability."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from service.deps import ServicesDep
from service.errors import PROBLEM_RESPONSES
from service.responses import SafeJSONResponse
from service.schemas.decoupling import DecouplingRequest, DecouplingResponse
from service.solve import solve

router = APIRouter(prefix="/v1/decoupling", tags=["analysis"], responses=PROBLEM_RESPONSES)


@router.post(
    "",
    response_model=DecouplingResponse,
    summary="Decoupling vector fields of an actuator set, and kinematic controllability",
)
async def decoupling(body: DecouplingRequest, services: ServicesDep) -> Response:
    analysis = await solve(services, "decoupling", DecouplingResponse, body)
    return SafeJSONResponse(analysis.json)
