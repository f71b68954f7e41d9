"""``POST /v1/trims``: one relative equilibrium of the full model (``models.trims``).

A trim takes tens of milliseconds (a Newton solve on a casadi function), so it is
answered in the server's thread pool, not in a solver process.  An infeasible trim (a
command beyond its bound, no solution) is a 200 with ``status`` ``infeasible`` and the
reason: the request was well formed and the answer is about the vehicle.  A request
that names no trim (a reduced vehicle or non-physical actuators, an rpm beyond the
propeller's bound, a rudder for a set without one, an ideal fluid) is a 422 naming the
field.
"""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from service.errors import PROBLEM_RESPONSES
from service.schemas.trims import TrimRequest, TrimResponse
from service.usecases import trims

router = APIRouter(prefix="/v1/trims", tags=["trims"], responses=PROBLEM_RESPONSES)


@router.post(
    "",
    response_model=TrimResponse,
    summary="A trim: a steady straight run, turn, climb, dive or helix of the full model",
    description="The relative equilibrium of the full dynamics at the propeller's rpm, "
    "with the turn given by its rate (deg/s, positive to starboard) or by the rudder, "
    "and the depth rate (m/s, positive down): its body velocity, attitude, commands "
    "with their margins to every bound, turn radius and eigenvalues.  A trim whose "
    "command passes its bound is answered with status 'infeasible' and the reason.",
)
async def create_trim(body: TrimRequest) -> TrimResponse:
    return await run_in_threadpool(trims.run, body)
