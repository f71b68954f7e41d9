"""Liveness, readiness and Prometheus metrics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field

from service.deps import MetricsDep
from service.jobs import JobBackend
from service.metrics import CONTENT_TYPE
from service.pool import SolvePool

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: str = Field(examples=["ok"])


class Readiness(BaseModel):
    status: str = Field(examples=["ready"])
    jobs_backend: str = Field(default="embedded", description="engine of the jobs")
    solver_processes: int = Field(
        description="job solver processes alive (embedded), or Celery workers alive (celery)"
    )
    plan_processes: int = Field(default=0, description="plan and survey processes alive")
    jobs: dict[str, int] = Field(description="jobs in the store by state")


@router.get("/healthz", response_model=Health, summary="Liveness: the event loop answers")
async def healthz() -> Health:
    return Health(status="ok")


@router.get(
    "/readyz",
    response_model=Readiness,
    summary="Readiness: the job store answers and the solver processes live",
    responses={503: {"model": Readiness, "description": "not ready"}},
)
def readyz(request: Request, response: Response) -> Readiness:
    manager: JobBackend | None = request.app.state.jobs
    if manager is None or not manager.started:
        response.status_code = 503
        return Readiness(status="starting", solver_processes=0, jobs={})
    alive = manager.alive_workers()
    counts = manager.counts()
    solves: SolvePool | None = request.app.state.solves
    plans = solves.alive() if solves is not None else 0
    ready = manager.ready() and (solves is None or plans == solves.workers)
    if not ready:
        response.status_code = 503
    return Readiness(
        status="ready" if ready else "degraded",
        jobs_backend=manager.name,
        solver_processes=alive,
        plan_processes=plans,
        jobs=counts,
    )


@router.get(
    "/metrics",
    summary="Prometheus metrics (text exposition format)",
    response_class=Response,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
)
def metrics(request: Request, metrics: MetricsDep) -> Response:
    manager: JobBackend | None = request.app.state.jobs
    if manager is not None and manager.started:
        counts, alive = manager.counts(), manager.alive_workers()
    else:
        counts, alive = {}, 0
    return Response(metrics.render(counts, alive), media_type=CONTENT_TYPE)
