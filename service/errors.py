"""Errors as ``application/problem+json`` (RFC 9457), never a bare 500.

* Schema errors (pydantic): 422, with ``errors`` listing each bad field by its
  path (``body.goal.quaternion``) and ``detail`` summarising them.
* Domain errors (a metric that is not positive definite, an empty actuator set, an
  unreachable goal, ...): 422 with the offending ``field`` and a ``detail``.
* Limits (body size, intervals, horizon, survey legs, samples): 413 or 422.
* Anything unexpected is logged with the request id and answered 500 with a
  problem document, so a client always gets JSON it can read.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from models.errors import ModelError
from service.responses import SafeJSONResponse

PROBLEM_MEDIA_TYPE = "application/problem+json"
logger = logging.getLogger("service.errors")


class ServiceError(Exception):
    """A request the service understood but will not carry out.

    ``field`` is the dotted path of the offending input (``body.intervals``), if any.
    """

    status = 422
    title = "Unprocessable request"
    type = "/problems/domain-error"

    def __init__(
        self,
        detail: str,
        field: str | None = None,
        status: int | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.field = field
        self.headers = headers  # of the answer (``Retry-After`` of a 429)
        if status is not None:
            self.status = status


class LimitExceeded(ServiceError):
    """A request larger than the service's limits (:class:`service.settings.Settings`)."""

    title = "Limit exceeded"
    type = "/problems/limit-exceeded"


class NotFound(ServiceError):
    status = 404
    title = "Not found"
    type = "/problems/not-found"


class Conflict(ServiceError):
    status = 409
    title = "Conflict"
    type = "/problems/conflict"


class Unavailable(ServiceError):
    status = 503
    title = "Service unavailable"
    type = "/problems/unavailable"


class TooManyJobs(ServiceError):
    status = 429
    title = "Too many jobs"
    type = "/problems/too-many-jobs"


# A domain error (``field``, ``reason``) carried back from a solver process (the one
# field-error type, models.errors).
DomainFailure = ModelError


class FieldError(BaseModel):
    """One schema error: where it is, and what is wrong."""

    path: str = Field(description="dotted location of the bad field, e.g. body.goal.quaternion")
    loc: list[str | int]
    msg: str
    type: str


class Problem(BaseModel):
    """An RFC 9457 problem document; some kinds add members (``plan`` for an
    unreachable goal)."""

    model_config = ConfigDict(extra="allow")

    type: str = Field("about:blank", description="URI reference naming the kind of problem")
    title: str
    status: int
    detail: str
    instance: str | None = Field(None, description="the request path")
    field: str | None = Field(None, description="dotted path of the offending input")
    errors: list[FieldError] | None = Field(None, description="schema errors, one per field")
    request_id: str | None = None

    model_config = ConfigDict(
        extra="allow",
        json_schema_extra={
            "examples": [
                {
                    "type": "/problems/domain-error",
                    "title": "Unprocessable request",
                    "status": 422,
                    "detail": "metric: must be positive definite (smallest eigenvalue -1)",
                    "field": "body.vehicle.metric",
                    "instance": "/v1/plans",
                }
            ]
        },
    )


@dataclass(frozen=True)
class ProblemInfo:
    """The members of a problem document that say what went wrong: its HTTP
    ``status``, ``title``, ``detail``, ``type`` (a URI reference), the offending
    ``field`` (dotted path) and the schema ``errors``, one per field."""

    status: int
    title: str
    detail: str
    type: str = "about:blank"
    field: str | None = None
    errors: Sequence[FieldError] | None = None


def problem_response(
    request: Request,
    info: ProblemInfo,
    *,
    headers: dict[str, str] | None = None,
    extensions: dict[str, Any] | None = None,
) -> JSONResponse:
    """An RFC 9457 document of ``info`` about ``request`` (its path the ``instance``,
    its id the ``request_id``); ``extensions`` are added as members (RFC 9457, 3.2)."""
    problem = Problem(
        type=info.type,
        title=info.title,
        status=info.status,
        detail=info.detail,
        instance=request.url.path,
        field=info.field,
        errors=list(info.errors) if info.errors is not None else None,
        request_id=getattr(request.state, "request_id", None),
    )
    content = {**problem.model_dump(exclude_none=True), **(extensions or {})}
    return SafeJSONResponse(
        content,
        status_code=info.status,
        media_type=PROBLEM_MEDIA_TYPE,
        headers=headers,
    )


# Labels pydantic puts in an error's location for the member of a union it tried: the
# tags of the request schemas' tagged unions (``service.schemas.common``), and its own
# names of untagged members (``list[float]``, ``function-after[...]``).
UNION_TAGS = frozenset(
    {
        "VehiclePreset",
        "VehiclePresetWithParameters",
        "VehicleParameters",
        "MetricDiagonal",
        "MetricMatrix",
        "PresetActuators",
        "CoordinateActuators",
        "FieldActuators",
        "ThrusterActuators",
        "PhysicalActuators",
        "HorizonFixed",
        "HorizonRange",
    }
)


def _union_member(part: object) -> bool:
    return isinstance(part, str) and (part in UNION_TAGS or "[" in part)


def dotted_path(loc: Sequence[Any]) -> str:
    """``("body", "goal", "quaternion", 0)`` -> ``body.goal.quaternion[0]``; the labels
    of union members (``body.vehicle.VehicleParameters.metric``) are left out."""
    out = ""
    for part in loc:
        if _union_member(part):
            continue
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def field_errors(errors: Sequence[Any]) -> list[FieldError]:
    """Pydantic's error list without ``input`` and ``ctx`` (large, or not JSON)."""
    result = []
    for e in errors:
        loc = [p if isinstance(p, int) else str(p) for p in e.get("loc", ())]
        result.append(
            FieldError(
                path=dotted_path(loc), loc=loc, msg=str(e.get("msg")), type=str(e.get("type"))
            )
        )
    return result


def domain_field(field: str | None) -> str | None:
    """A domain error names a field of the request body (``vehicle.metric``)."""
    if not field:
        return None
    return field if field.startswith(("body", "query", "path")) else f"body.{field}"


async def _validation_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = field_errors(exc.errors())
    summary = "; ".join(f"{e.path}: {e.msg}" for e in errors[:5]) or "invalid request"
    if len(errors) > 5:
        summary += f"; and {len(errors) - 5} more"
    info = ProblemInfo(
        422,
        "Invalid request",
        summary,
        type="/problems/validation-error",
        field=errors[0].path if errors else None,
        errors=errors,
    )
    return problem_response(request, info)


async def _service_error_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ServiceError)
    info = ProblemInfo(exc.status, exc.title, exc.detail, type=exc.type, field=exc.field)
    return problem_response(request, info, headers=exc.headers)


async def _domain_error_handler(request: Request, exc: Exception) -> JSONResponse:
    """A :class:`models.errors.ModelError` (from the library or a use-case, or carried
    back from a solver process): ``field`` + ``reason``."""
    field = domain_field(getattr(exc, "field", None))
    reason = getattr(exc, "reason", None) or str(exc)
    detail = f"{field.removeprefix('body.')}: {reason}" if field else str(reason)
    info = ProblemInfo(
        422, "Unprocessable request", detail, type="/problems/domain-error", field=field
    )
    return problem_response(request, info)


_METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS")


def allowed_methods(request: Request) -> list[str]:
    """Every method some route serves at the request's path.

    Starlette's own ``Allow`` names the methods of the first route whose path matches;
    ``GET`` and ``POST /v1/refinements`` are two routes, and a 405 must list both
    (RFC 9110, 15.5.6)."""
    routes = request.app.router.routes
    return [
        method
        for method in _METHODS
        if any(
            route.matches({**request.scope, "method": method})[0] == Match.FULL for route in routes
        )
    ]


async def _http_exception_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
    title = {400: "Bad request", 404: "Not found", 405: "Method not allowed"}.get(
        exc.status_code, "HTTP error"
    )
    headers = dict(exc.headers or {})
    if exc.status_code == 405:
        methods = allowed_methods(request)
        if methods:
            headers["Allow"] = ", ".join(methods)
    return problem_response(
        request, ProblemInfo(exc.status_code, title, detail), headers=headers or None
    )


async def _unexpected_handler(request: Request, exc: Exception) -> JSONResponse:
    logger.exception("unhandled error", extra={"path": request.url.path})
    info = ProblemInfo(
        500,
        "Internal error",
        f"the service failed on this request ({type(exc).__name__}); it has been logged",
        type="/problems/internal-error",
    )
    return problem_response(request, info)


def domain_error_types() -> tuple[type[Exception], ...]:
    """The one field-error type (``ModelError``, the use-cases' ``DomainError``, a
    solver process's ``DomainFailure``: :class:`models.errors.ModelError`)."""
    return (ModelError,)


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, _validation_handler)
    app.add_exception_handler(ServiceError, _service_error_handler)
    for exc_type in domain_error_types():
        app.add_exception_handler(exc_type, _domain_error_handler)
    app.add_exception_handler(StarletteHTTPException, _http_exception_handler)
    app.add_exception_handler(Exception, _unexpected_handler)


def _problem_content() -> dict[str, Any]:
    return {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}}


PROBLEM_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"model": Problem, "description": "Body not readable", "content": _problem_content()},
    413: {"model": Problem, "description": "Request body too large", "content": _problem_content()},
    429: {
        "model": Problem,
        "description": "Solvers busy; retry later",
        "content": _problem_content(),
    },
    422: {
        "model": Problem,
        "description": "Schema error (``errors`` lists each bad field) or domain error",
        "content": _problem_content(),
    },
}
NOT_FOUND_RESPONSES: dict[int | str, dict[str, Any]] = {
    404: {"model": Problem, "description": "No such resource", "content": _problem_content()},
}
