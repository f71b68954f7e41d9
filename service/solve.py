"""One timed solve of a synchronous kind, as every route runs it.

:func:`solve` sends the request to the solver pool (:mod:`service.pool`) under the
service's time limit, records the solve's metric (its kind, its outcome, its seconds)
whatever happens, and validates the answer into the kind's response model
(:data:`service.registry.KINDS`), so that a route reads typed fields, not dict keys.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from pydantic import BaseModel

from service.cache import request_key
from service.deps import Services
from service.registry import KINDS

JSON = dict[str, Any]
R = TypeVar("R", bound=BaseModel)


@dataclass(frozen=True)
class Solved(Generic[R]):
    """A solve's answer: ``model``, validated into the kind's response model, for the
    route to read; ``json``, the use-case's own ``model_dump(mode="json")``, for it to
    serve as it is (dumping the model again would cost time and change nothing)."""

    model: R
    json: JSON


def _succeeded(_: Any) -> str:
    return "succeeded"


async def solve(
    services: Services,
    kind: str,
    response: type[R],
    request: BaseModel | JSON,
    *,
    outcome: Callable[[R], str] = _succeeded,
    metric: str | None = None,
    cached: bool = False,
    **options: Any,
) -> Solved[R]:
    """Solve ``request`` (a model, or JSON) as ``kind`` in the solver pool.

    Parameters
    ----------
    services : Services
        The pool, settings (``sync_time_limit_s``), metrics and plan cache.
    kind : str
        A sync kind of :data:`service.registry.KINDS`.
    response : type
        The kind's response model (checked against the registry's).
    outcome : callable
        The metric's outcome of an answer (``"failed"`` when the solve raises).
    metric : str, optional
        The metric's kind label, when it is not ``kind`` (a survey's export counts as a
        survey).
    cached : bool
        Answer a request seen before from the plan cache (the planners are seeded: the
        same request, the same answer), keyed on the request and ``options``.
    **options
        The use-case's keyword options (``max_samples``, ``max_legs``, ...).
    """
    assert KINDS[kind].response is response, f"{kind}: not its response model"
    label = metric or kind
    started = time.perf_counter()
    body = request.model_dump(mode="json") if isinstance(request, BaseModel) else request
    key = request_key(body, *options.values()) if cached else None
    if key is not None:
        hit = services.cache.get(key)
        if hit is not None:
            services.metrics.observe_solve(label, "cached", time.perf_counter() - started)
            return Solved(response.model_validate(hit), hit)
    status = "failed"
    try:
        result = await services.solves.run(
            kind, body, timeout_s=services.settings.sync_time_limit_s, **options
        )
        model = response.model_validate(result)
        status = outcome(model)
        if key is not None:
            services.cache.put(key, result)
        return Solved(model, result)
    finally:
        services.metrics.observe_solve(label, status, time.perf_counter() - started)
