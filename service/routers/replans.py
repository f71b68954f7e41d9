"""``POST /v1/replans``: a plan from where the vehicle is, with the actuator set as it now
is (docs/replanning.md); the use-case is :mod:`service.usecases.replan`, a sync kind of
the registry.

Every answer about the vehicle is a 200 with its ``status``: ``planned``, ``unflyable``,
or ``unreachable`` with the reason, the crippled set's analysis and the alternatives (the
answer an operator needs, not a refusal: the request was well formed and the answer is
about the vehicle, as ``POST /v1/trims`` answers ``infeasible``).  A request that names
no re-plan is a 422 naming its field.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from service.deps import ServicesDep
from service.errors import PROBLEM_RESPONSES
from service.responses import SafeJSONResponse
from service.schemas.replans import ReplanRequest, ReplanResponse
from service.solve import solve

router = APIRouter(prefix="/v1/replans", tags=["replans"], responses=PROBLEM_RESPONSES)


@router.post(
    "",
    response_model=ReplanResponse,
    summary="A re-plan from a moving start with the actuator set as it now is",
    description="From the start's pose, body velocity and commands in effect to the goal (a "
    "pose, or a position with its heading free): for a physical set a recovery maneuver onto "
    "a trim and the word of trims and maneuvers, flown in closed loop from the given state; "
    "for a crippled set (a fin jammed or lost, the propeller lost) what remains, and where "
    "the goal is out of reach the reason and the alternatives (a loiter circle flown in "
    "closed loop, the nearest reachable point, the surface and its rate); for the reduced "
    "models a stop along the decoupled motion the start is on, then the kinematic plan.",
)
async def create_replan(body: ReplanRequest, services: ServicesDep) -> Response:
    replan = await solve(
        services,
        "replan",
        ReplanResponse,
        body,
        outcome=lambda answer: answer.status,
        max_samples=services.settings.max_samples,
    )
    return SafeJSONResponse(replan.json)
