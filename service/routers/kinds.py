"""The routes of the sync kinds that are answered as they are: one ``POST`` per kind of
:data:`service.registry.KINDS` with a :class:`~service.registry.Route`.

Each takes the kind's request model as its body, solves it in a solver process
(:func:`service.solve.solve`: the time limit, the metric) and answers the response
model's JSON: ``POST /v1/decoupling`` is one.  A new such endpoint is a schema, a
use-case and its registry entry, and no route to write (``docs/architecture.md``).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import Response

from service.deps import ServicesDep
from service.errors import PROBLEM_RESPONSES
from service.registry import KINDS, Kind
from service.responses import SafeJSONResponse
from service.solve import solve

router = APIRouter(responses=PROBLEM_RESPONSES)


def _add(kind: Kind) -> None:
    route = kind.route
    assert route is not None and kind.mode == "sync"

    async def endpoint(body: Any, services: ServicesDep) -> Response:
        answer = await solve(services, kind.name, kind.response, body)
        return SafeJSONResponse(answer.json)

    endpoint.__annotations__["body"] = kind.request  # FastAPI reads the body's model here
    router.post(
        route.path,
        response_model=kind.response,
        summary=route.summary,
        description=route.description,
        tags=list(route.tags),
        name=route.name,
    )(endpoint)


for _kind in KINDS.values():
    if _kind.route is not None:
        _add(_kind)
