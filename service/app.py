"""The FastAPI application factory.

``create_app(settings)`` builds a new app each call: its metrics registry, its job
store and solver processes (opened by the lifespan, closed at shutdown) and its
middleware belong to it, so tests run several side by side.  Serve it with
``auvplan serve`` or ``uvicorn --factory service.app:create_app``.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import AsyncIterator, Mapping
from contextlib import asynccontextmanager
from importlib.resources import files
from typing import Any

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from service.backends import create_backend
from service.cache import ResultCache
from service.errors import install_error_handlers
from service.jobs import Job, JobStore
from service.metrics import Metrics
from service.observability import BodyLimitMiddleware, RequestContextMiddleware
from service.pool import SolvePool
from service.responses import SafeJSONResponse
from service.settings import Settings, get_settings
from service.tasks import job_tasks, judge_result

logger = logging.getLogger("service.app")

API_VERSION = "0.1.0"
DESCRIPTION = """
Motion plans for under-actuated underwater vehicles (torpedo AUVs such as REMUS 100):
decoupling vector fields of an actuator set, kinematic plans with their open-loop
controls checked by simulating the full dynamics, lawnmower surveys, and
direct-collocation refinements (asynchronous jobs).  SI units; body velocities
`(u, v, w, p, q, r)`; NED positions; quaternions `(w, x, y, z)` body to NED.
Errors are `application/problem+json` (RFC 9457).
"""

# Routers, by module of service.routers (one per resource).
ROUTERS = (
    "health",
    "vehicles",
    "actuator_sets",
    "connection",
    "decoupling",
    "plans",
    "survey",
    "refinements",
    "exports",
    "trims",
)

# Job kinds and the task each runs (service.tasks.JOB_TASKS, the registry).
TASKS: dict[str, str] = job_tasks()


def available_routers() -> list[Any]:
    return [importlib.import_module(f"service.routers.{name}").router for name in ROUTERS]


def _install_offline_docs(app: FastAPI) -> None:
    """``/docs`` and ``/redoc`` with their scripts and styles from an installed package
    (fastapi-offline's copies of swagger-ui and redoc), never from a CDN."""
    static = files("fastapi_offline") / "static"
    app.mount("/static/docs", StaticFiles(directory=str(static)), name="docs-static")

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_swagger_ui_html(
            openapi_url=f"{root}{app.openapi_url}",
            title=f"{app.title} - Swagger UI",
            swagger_js_url=f"{root}/static/docs/swagger-ui-bundle.js",
            swagger_css_url=f"{root}/static/docs/swagger-ui.css",
            swagger_favicon_url=f"{root}/static/docs/favicon.png",
            swagger_ui_parameters={"tryItOutEnabled": True, "displayRequestDuration": True},
        )

    @app.get("/redoc", include_in_schema=False)
    async def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_redoc_html(
            openapi_url=f"{root}{app.openapi_url}",
            title=f"{app.title} - ReDoc",
            redoc_js_url=f"{root}/static/docs/redoc.standalone.js",
            redoc_favicon_url=f"{root}/static/docs/favicon.png",
            with_google_fonts=False,
        )


def create_app(
    settings: Settings | None = None, *, tasks: Mapping[str, str] | None = None
) -> FastAPI:
    """A new app.  ``settings`` default to :func:`get_settings`; ``tasks`` (job kind to
    ``"module:function"``) to the registry plus ``settings.extra_job_tasks``."""
    settings = settings if settings is not None else get_settings()
    metrics = Metrics()
    kinds = dict(job_tasks(settings.extra_job_tasks) if tasks is None else tasks)

    def observe_job(job: Job, seconds: float) -> None:
        status = job.state
        if job.result is not None and isinstance(job.result.get("status"), str):
            status = f"{job.state}:{job.result['status']}"
        metrics.observe_solve(job.kind, status, seconds)

    def judge_job(kind: str, result: dict[str, Any]) -> dict[str, Any] | None:
        return judge_result(kind, result)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        current = app.dependency_overrides.get(get_settings, get_settings)()
        store = JobStore(current.db_path)
        manager = create_backend(current, store, kinds, on_finished=observe_job, judge=judge_job)
        manager.start()
        solves = SolvePool(current.plan_workers)
        solves.start()
        app.state.jobs = manager
        app.state.solves = solves
        logger.info(
            "service started",
            extra={
                "db_path": str(current.db_path),
                "jobs_backend": manager.name,
                "workers": current.workers,
            },
        )
        try:
            yield
        finally:
            solves.shutdown()
            app.state.solves = None
            manager.shutdown()
            store.close()
            app.state.jobs = None
            logger.info("service stopped")

    app = FastAPI(
        title="auvplan",
        version=API_VERSION,
        description=DESCRIPTION,
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
        default_response_class=SafeJSONResponse,
    )
    app.state.metrics = metrics
    app.state.plan_cache = ResultCache(settings.plan_cache_size)
    app.state.jobs = None
    app.state.solves = None
    app.dependency_overrides[get_settings] = lambda: settings
    install_error_handlers(app)
    for router in available_routers():
        app.include_router(router)
    _install_offline_docs(app)
    # Outermost first: the request id must exist before the body limit answers.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    app.add_middleware(RequestContextMiddleware, metrics=metrics)
    return app
