"""``POST /v1/plans``: a kinematic plan, answered synchronously.

The plan is computed in a solver process (:mod:`service.pool`).  A goal that the
decoupling fields cannot reach is a domain error (422, ``/problems/unreachable-goal``)
whose problem document carries the planner's whole answer under ``plan``: the
directions that cannot change and the closest configuration reached.  An exact plan
that the tracking feedback cannot fly (its nominal closed loop misses the goal
tolerance) is 422 ``/problems/unflyable-plan``, with the plan and its closed-loop
figures under ``plan``.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from service.deps import Services, ServicesDep
from service.errors import PROBLEM_RESPONSES, ProblemInfo, problem_response
from service.responses import SafeJSONResponse
from service.schemas.plans import PlanRequest, PlanResponse
from service.solve import Solved, solve

router = APIRouter(prefix="/v1/plans", tags=["plans"], responses=PROBLEM_RESPONSES)


async def compute_plan(request: PlanRequest, services: Services) -> Solved[PlanResponse]:
    """The plan (``status`` planned, unreachable or unflyable); metrics recorded; a
    request seen before answered from the plan cache."""
    return await solve(
        services,
        "plan",
        PlanResponse,
        request,
        outcome=lambda plan: plan.status,
        cached=True,
        max_samples=services.settings.max_samples,
    )


# status -> (title, detail when the plan gives no reason, problem type, field)
_NOT_PLANNED = {
    "unflyable": (
        "Plan cannot be flown",
        "the closed loop does not reach the goal",
        "/problems/unflyable-plan",
        "body.tracking",
    ),
    "unreachable": (
        "Unreachable goal",
        "the decoupling fields cannot reach the goal",
        "/problems/unreachable-goal",
        "body.goal",
    ),
}


def unreachable(http_request: Request, plan: Solved[PlanResponse]) -> Response:
    """The 422 problem of a plan that is not ``planned``: an unreachable goal, or an
    exact plan that even the closed loop cannot fly (``unflyable``)."""
    title, default, type_, field = _NOT_PLANNED[plan.model.status]
    info = ProblemInfo(422, title, plan.model.reason or default, type=type_, field=field)
    return problem_response(http_request, info, extensions={"plan": plan.json})


@router.post(
    "",
    response_model=PlanResponse,
    summary="A kinematic plan from start to goal, with its controls and tracking feedback",
    description="Concatenated kinematic motions of verified decoupling fields, each a "
    "rest-to-rest motion, with the feedforward controls, the time-varying LQR gains that "
    "hold the vehicle on it, and its closed-loop flight on the full forced dynamics "
    "(nominal, model error, initial offset, current).  An unreachable goal, or an exact "
    "plan the closed loop cannot fly, is answered 422 with the diagnosis.",
)
async def create_plan(body: PlanRequest, http_request: Request, services: ServicesDep) -> Response:
    plan = await compute_plan(body, services)
    if plan.model.status != "planned":
        return unreachable(http_request, plan)
    return SafeJSONResponse(plan.json)
