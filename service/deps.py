"""Request dependencies (``Annotated`` aliases): settings, the job backend, the solver
pool, metrics and plan cache (together: :data:`ServicesDep`), and the owner of the
request (the digest of its API key, :mod:`service.auth`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from service.cache import ResultCache
from service.errors import Unavailable
from service.jobs import JobBackend
from service.metrics import Metrics
from service.pool import SolvePool
from service.settings import Settings, get_settings

SettingsDep = Annotated[Settings, Depends(get_settings)]


def get_jobs(request: Request) -> JobBackend:
    manager: JobBackend | None = getattr(request.app.state, "jobs", None)
    if manager is None or not manager.started:
        raise Unavailable("the job store is not running")
    return manager


def get_metrics(request: Request) -> Metrics:
    metrics: Metrics = request.app.state.metrics
    return metrics


def get_solves(request: Request) -> SolvePool:
    pool: SolvePool | None = getattr(request.app.state, "solves", None)
    if pool is None:
        raise Unavailable("the solver pool is not running")
    return pool


SolvesDep = Annotated[SolvePool, Depends(get_solves)]
JobsDep = Annotated[JobBackend, Depends(get_jobs)]
MetricsDep = Annotated[Metrics, Depends(get_metrics)]


def get_plan_cache(request: Request) -> ResultCache:
    cache: ResultCache = request.app.state.plan_cache
    return cache


PlanCacheDep = Annotated[ResultCache, Depends(get_plan_cache)]


def get_owner(request: Request) -> str | None:
    """The SHA-256 digest of the request's API key (set by
    :class:`service.auth.ApiKeyMiddleware`), or None when no keys are configured."""
    owner = getattr(request.state, "owner", None)
    return owner if isinstance(owner, str) else None


OwnerDep = Annotated[str | None, Depends(get_owner)]


@dataclass(frozen=True)
class Services:
    """What a synchronous route needs of the app: the solver pool, the settings, the
    metrics and the plan cache (one dependency, :data:`ServicesDep`)."""

    solves: SolvePool
    settings: Settings
    metrics: Metrics
    cache: ResultCache


def get_services(
    solves: SolvesDep, settings: SettingsDep, metrics: MetricsDep, cache: PlanCacheDep
) -> Services:
    return Services(solves, settings, metrics, cache)


ServicesDep = Annotated[Services, Depends(get_services)]
