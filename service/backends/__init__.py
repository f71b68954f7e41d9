"""Job engines behind :class:`service.jobs.JobBackend`: ``embedded`` and ``celery``.

Only :func:`create_backend` is imported by the app; the Celery modules are imported
only when that engine is chosen, so the default needs no Celery at run time.
"""

from __future__ import annotations

from collections.abc import Mapping

from service.jobs import JobBackend, JobObserver, JobStore, OutcomeJudge
from service.settings import Settings

BACKENDS = ("embedded", "celery")


def create_backend(
    settings: Settings,
    store: JobStore,
    tasks: Mapping[str, str],
    *,
    on_finished: JobObserver | None = None,
    judge: OutcomeJudge | None = None,
) -> JobBackend:
    """The engine ``settings.jobs_backend`` over ``store``, not yet started."""
    common = {
        "time_limit_s": settings.job_time_limit_s,
        "rerun_interrupted": settings.rerun_interrupted_jobs,
        "max_attempts": settings.max_job_attempts,
        "on_finished": on_finished,
        "judge": judge,
        "retention_s": settings.job_retention_days * 86400.0,
    }
    if settings.jobs_backend == "celery":
        from service.backends.celery_backend import CeleryBackend

        if not settings.broker_url:
            raise ValueError("the celery jobs backend needs a broker URL (AUVPLAN_BROKER_URL)")
        return CeleryBackend(
            store,
            tasks,
            broker_url=settings.broker_url,
            result_url=settings.result_url,
            lease_s=settings.worker_lease_s,
            hard_margin_s=settings.hard_time_limit_margin_s,
            poll_s=settings.job_poll_s,
            **common,  # type: ignore[arg-type]
        )
    from service.backends.embedded import EmbeddedBackend

    return EmbeddedBackend(
        store,
        tasks,
        workers=settings.workers,
        warm_up=settings.warm_up,
        **common,  # type: ignore[arg-type]
    )
