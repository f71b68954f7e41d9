"""The FastAPI application factory.

``create_app(settings)`` builds a new app each call: its metrics registry, its job
store and solver processes (opened by the lifespan, closed at shutdown) and its
middleware belong to it, so tests run several side by side.  Serve it with
``auvplan serve`` or ``uvicorn --factory service.app:create_app``.
"""

from __future__ import annotations

import asyncio
import importlib
import logging
import time
from collections.abc import AsyncIterator, Callable, Mapping
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from importlib.resources import files
from typing import Any

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from service.auth import ApiKeyMiddleware, ApiKeys
from service.backends import create_backend
from service.cache import ResultCache
from service.errors import install_error_handlers
from service.jobs import Job, JobStore
from service.metrics import Metrics
from service.observability import BodyLimitMiddleware, RequestContextMiddleware
from service.pool import SOLVES, SolvePool
from service.responses import SafeJSONResponse
from service.settings import Settings, get_settings
from service.tasks import job_tasks, judge_result
from service.warm import WARM_UP, WARM_UP_TASK, warm_up_task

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
    "kinds",  # the sync kinds answered as they are (registry routes): /v1/decoupling
    "plans",
    "survey",
    "refinements",
    "exports",
    "trims",
    "replans",
)

# Job kinds and the task each runs (service.tasks.JOB_TASKS, read off the registry).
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


async def warm_up_solves(solves: SolvePool) -> dict[str, Any]:
    """Each plan process (or this process, with none) does its warm-up
    (:mod:`service.warm`): one process first, which compiles the kernels into numba's
    cache, then the others at once, which load them (concurrent requests take distinct
    free processes; a process asked twice answers the second at once, and is counted
    by its pid).  The first process's figures."""
    if solves.workers == 0:
        return await asyncio.to_thread(warm_up_task, {})
    try:
        first = await solves.run(WARM_UP, {}, timeout_s=600.0)
    except Exception as exc:  # noqa: BLE001 - a cold process still serves; its first request pays
        logger.warning("plan process not warmed", extra={"error": repr(exc)})
        return {}
    pids = {first.get("pid")}
    for _ in range(solves.workers):  # (a few rounds at most: each warms the free ones)
        missing = solves.workers - len(pids)
        if missing <= 0:
            break
        runs = [solves.run(WARM_UP, {}, timeout_s=600.0) for _ in range(missing)]
        done = await asyncio.gather(*runs, return_exceptions=True)
        failed = [repr(r) for r in done if isinstance(r, BaseException)]
        if failed:
            logger.warning("plan process not warmed", extra={"error": "; ".join(failed)})
            break
        pids |= {r.get("pid") for r in done if isinstance(r, dict)}
    return first


async def _wait_warm(manager: Any) -> None:
    """Until the job engine's processes are warm (the embedded engine's), 10 min at most."""
    warmed = getattr(manager, "warmed", None)
    deadline = time.monotonic() + 600.0
    while warmed is not None and not warmed() and time.monotonic() < deadline:
        await asyncio.sleep(0.05)


def _install_bearer_scheme(app: FastAPI, keys: ApiKeys) -> None:
    """With keys, the OpenAPI document declares the bearer scheme on every operation
    (and none on the public ones), so that the docs' "Authorize" sends the key.  The
    document is made now, once the routes are in (FastAPI serves a set
    ``openapi_schema`` as it is)."""
    schema = app.openapi()
    schema.setdefault("components", {})["securitySchemes"] = {
        "apiKey": {
            "type": "http",
            "scheme": "bearer",
            "description": "an API key: `Authorization: Bearer KEY`",
        }
    }
    for path, operations in schema.get("paths", {}).items():
        for operation in operations.values():
            if isinstance(operation, dict):
                operation["security"] = [] if keys.is_public(path) else [{"apiKey": []}]
    app.openapi_schema = schema


def _observer(metrics: Metrics) -> Callable[[Job, float], None]:
    """The job engines' ``on_finished``: a finished job's metric, its state and (for a
    result that has one) the result's status, as ``succeeded:solved``."""

    def observe_job(job: Job, seconds: float) -> None:
        status = job.state
        if job.result is not None and isinstance(job.result.get("status"), str):
            status = f"{job.state}:{job.result['status']}"
        metrics.observe_solve(job.kind, status, seconds)

    return observe_job


async def _warm(current: Settings, solves: SolvePool, manager: Any) -> None:
    """Start the job engine, warming the solver processes first when the settings say
    so.  Before the lifespan yields uvicorn does not listen: no request (and no
    readiness probe) is answered before the processes are warm.  The plan processes
    first (one compiles into numba's cache, the others load it), then the job
    engine's, which load it too."""
    started = time.perf_counter()
    warmed: dict[str, Any] = {}
    if current.warm_up:
        warmed = await warm_up_solves(solves)
    manager.start()
    if current.warm_up:
        await _wait_warm(manager)
        logger.info(
            "solver processes warmed",
            extra={
                "seconds": round(time.perf_counter() - started, 3),
                **{k: round(float(v), 3) for k, v in warmed.items() if k.endswith("_s")},
            },
        )


def _log_start(current: Settings, keys: ApiKeys, manager: Any) -> None:
    if keys.enabled:
        logger.info(
            "API keys required",
            extra={"keys": len(keys.digests), "max_jobs_per_key": current.max_jobs_per_key},
        )
    else:
        logger.warning(
            "no API keys configured: anyone who reaches the port may use the service "
            "and read or cancel every job (set AUVPLAN_API_KEYS or AUVPLAN_API_KEYS_FILE)"
        )
    logger.info(
        "service started",
        extra={
            "db_path": str(current.db_path),
            "jobs_backend": manager.name,
            "workers": current.workers,
        },
    )


def _lifespan(
    kinds: Mapping[str, str], keys: ApiKeys, metrics: Metrics
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """The app's lifespan: its job store, job engine (running ``kinds``) and solver
    processes, opened at start-up (with the settings the app is served with) and closed
    at shutdown."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        current = app.dependency_overrides.get(get_settings, get_settings)()
        store = JobStore(current.db_path)
        manager = create_backend(
            current, store, kinds, on_finished=_observer(metrics), judge=judge_result
        )
        solves = SolvePool(current.plan_workers, {**SOLVES, WARM_UP: WARM_UP_TASK})
        solves.start()
        await _warm(current, solves, manager)
        app.state.jobs = manager
        app.state.solves = solves
        _log_start(current, keys, manager)
        try:
            yield
        finally:
            solves.shutdown()
            app.state.solves = None
            manager.shutdown()
            store.close()
            app.state.jobs = None
            logger.info("service stopped")

    return lifespan


def create_app(
    settings: Settings | None = None, *, tasks: Mapping[str, str] | None = None
) -> FastAPI:
    """A new app.  ``settings`` default to :func:`get_settings`; ``tasks`` (job kind to
    ``"module:function"``) to the registry plus ``settings.extra_job_tasks``."""
    settings = settings if settings is not None else get_settings()
    metrics = Metrics()
    kinds = dict(job_tasks(settings.extra_job_tasks) if tasks is None else tasks)
    keys = ApiKeys.from_settings(settings)  # a bad keys file stops the start here
    app = FastAPI(
        title="auvplan",
        version=API_VERSION,
        description=DESCRIPTION,
        docs_url=None,
        redoc_url=None,
        lifespan=_lifespan(kinds, keys, metrics),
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
    if keys.enabled:
        _install_bearer_scheme(app, keys)
    # Outermost first: the request id must exist before the body limit answers.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    # the key before the body is read; after the request id, which its 401 carries
    app.add_middleware(ApiKeyMiddleware, keys=keys)
    app.add_middleware(RequestContextMiddleware, metrics=metrics)
    return app
