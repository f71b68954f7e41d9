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

import time
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response

from service.cache import request_key
from service.deps import MetricsDep, PlanCacheDep, SettingsDep, SolvesDep
from service.errors import PROBLEM_RESPONSES, problem_response
from service.responses import SafeJSONResponse
from service.schemas.plans import PlanRequest, PlanResponse

router = APIRouter(prefix="/v1/plans", tags=["plans"], responses=PROBLEM_RESPONSES)


async def compute_plan(
    request: PlanRequest,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> dict[str, Any]:
    """The plan as JSON (``status`` planned or unreachable); metrics recorded."""
    started = time.perf_counter()
    body = request.model_dump(mode="json")
    key = request_key(body, settings.max_samples)
    cached = cache.get(key)
    if cached is not None:  # the planner is seeded: the same request, the same plan
        metrics.observe_solve("plan", "cached", time.perf_counter() - started)
        return cached
    status = "failed"
    try:
        result = await solves.run(
            "plan", body, timeout_s=settings.sync_time_limit_s, max_samples=settings.max_samples
        )
        status = str(result.get("status", "planned"))
        cache.put(key, result)
        return result
    finally:
        metrics.observe_solve("plan", status, time.perf_counter() - started)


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


def unreachable(http_request: Request, result: dict[str, Any]) -> Response:
    """The 422 problem of a plan that is not ``planned``: an unreachable goal, or an
    exact plan that even the closed loop cannot fly (``unflyable``)."""
    title, default, type_, field = _NOT_PLANNED.get(
        str(result.get("status")), _NOT_PLANNED["unreachable"]
    )
    return problem_response(
        http_request,
        422,
        title,
        str(result.get("reason") or default),
        type_=type_,
        field=field,
        extensions={"plan": result},
    )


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
async def create_plan(
    body: PlanRequest,
    http_request: Request,
    solves: SolvesDep,
    settings: SettingsDep,
    metrics: MetricsDep,
    cache: PlanCacheDep,
) -> Response:
    result = await compute_plan(body, solves, settings, metrics, cache)
    if result.get("status") in ("unreachable", "unflyable"):
        return unreachable(http_request, result)
    return SafeJSONResponse(result)
