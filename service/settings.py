"""Service settings, from the environment (prefix ``AUVPLAN_``) or a ``.env`` file.

One cached :func:`get_settings` serves the whole process; tests override it with
``app.dependency_overrides[get_settings]`` or pass a :class:`Settings` to
:func:`service.app.create_app`.  Nothing is read at import time.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

from service.errors import LimitExceeded


class Settings(BaseSettings):
    """Every knob of the HTTP service.  Limits stop one request from taking the machine."""

    model_config = SettingsConfigDict(env_prefix="AUVPLAN_", env_file=".env", extra="ignore")

    # -- serving -----------------------------------------------------------
    host: str = Field(default="127.0.0.1", description="address uvicorn binds")
    port: int = Field(default=8000, ge=0, le=65535)
    db_path: Path = Field(default=Path("auvplan-jobs.sqlite3"), description="SQLite job store")
    workers: int = Field(
        default=2,
        ge=1,
        le=64,
        description="solver processes for jobs (embedded), or of one Celery worker",
    )
    log_level: str = Field(default="info")
    log_json: bool = Field(default=True, description="one JSON object per log line")

    plan_workers: int = Field(
        default=2, ge=0, le=64, description="processes for plans and surveys (0: in-process)"
    )
    plan_cache_size: int = Field(
        default=256, ge=0, description="plans kept for repeated requests (0: none)"
    )
    warm_up: bool = Field(
        default=True,
        description="compile the kernels and solve the example plan in each solver process "
        "before /readyz says ready (service/warm.py), so that no request pays for it",
    )
    sync_time_limit_s: float = Field(
        default=60.0, gt=0, description="limit of a synchronous solve (plan, survey)"
    )

    # -- jobs --------------------------------------------------------------
    jobs_backend: Literal["embedded", "celery"] = Field(
        default="embedded",
        description="engine of the jobs: solver processes here, or Celery workers on Redis",
    )
    broker_url: str | None = Field(
        default=None, description="Redis URL of the Celery broker (redis://host:6379/0)"
    )
    result_url: str | None = Field(
        default=None, description="Redis URL of the Celery result backend (default: the broker)"
    )
    worker_lease_s: float = Field(
        default=10.0,
        gt=0,
        description="a Celery worker whose heartbeat is this old is lost: its jobs run again",
    )
    hard_time_limit_margin_s: float = Field(
        default=10.0,
        gt=0,
        description="the hard time limit (SIGKILL of the pool process) above job_time_limit_s",
    )
    job_poll_s: float = Field(
        default=0.25,
        gt=0,
        le=10,
        description="period of the API's look at Celery jobs (also at once on each change)",
    )
    extra_job_tasks: str | None = Field(
        default=None,
        description='"module:MAPPING" of more job kinds (kind -> "module:function"), '
        "for the API and the workers alike",
    )
    job_time_limit_s: float = Field(default=300.0, gt=0, description="wall-clock limit of one job")
    max_wait_s: float = Field(default=60.0, ge=0, description="largest ?wait= a caller may ask for")
    rerun_interrupted_jobs: bool = Field(
        default=True, description="re-run jobs found running at start-up (else mark them failed)"
    )
    max_job_attempts: int = Field(default=2, ge=1, description="runs of one job across restarts")
    job_retention_days: float = Field(
        default=30.0, gt=0, description="finished jobs are deleted at start-up after this"
    )
    max_queued_jobs: int = Field(default=100, ge=1, description="jobs queued or running at once")

    # -- keys (service/auth.py) -------------------------------------------------
    api_keys: SecretStr | None = Field(
        default=None,
        description="API keys, comma-separated (Authorization: Bearer KEY); none: no checks",
    )
    api_keys_file: Path | None = Field(
        default=None, description="a file of API keys' SHA-256 hex digests, one a line"
    )
    max_jobs_per_key: int = Field(
        default=20, ge=1, description="jobs one key may have queued or running at once"
    )
    metrics_need_key: bool = Field(
        default=True, description="with keys configured, /metrics needs one too"
    )
    retry_after_s: int = Field(
        default=10, ge=1, description="Retry-After of a 429 (too many jobs queued)"
    )

    # -- request limits ------------------------------------------------------
    max_body_bytes: int = Field(default=1_000_000, ge=1024)
    max_intervals: int = Field(
        default=200, ge=1, description="collocation intervals of a refinement"
    )
    max_horizon_s: float = Field(
        default=3600.0, gt=0, description="duration of a plan or refinement"
    )
    max_survey_legs: int = Field(
        default=4001,
        ge=1,
        description="transects plus connections of a survey: 2000 lanes; congruent legs are "
        "planned once (1999 legs took 13 s), and a leg's answer is about 1.7 kB, so this "
        "bounds a survey response near 7 MB",
    )
    max_samples: int = Field(default=5000, ge=2, description="samples of a returned trajectory")


@lru_cache
def get_settings() -> Settings:
    """The process's settings (read once, from the environment)."""
    return Settings()


def check_solve_limits(
    intervals: int, horizon_s: float | list[float] | None, settings: Settings, root: str
) -> float | None:
    """Refuse (:class:`service.errors.LimitExceeded`, naming ``root.intervals`` or
    ``root.horizon_s``) a refinement's options beyond the service's limits: more
    collocation intervals than ``max_intervals``, a horizon (s; fixed, or the longer end
    of a range) beyond ``max_horizon_s``.  The longest horizon asked for, if any."""
    if intervals > settings.max_intervals:
        raise LimitExceeded(
            f"{intervals} intervals exceed the limit of {settings.max_intervals}",
            f"{root}.intervals",
        )
    longest = max(horizon_s) if isinstance(horizon_s, list) else horizon_s
    if longest is not None and longest > settings.max_horizon_s:
        raise LimitExceeded(
            f"a horizon of {longest:g} s exceeds the limit of {settings.max_horizon_s:g} s",
            f"{root}.horizon_s",
        )
    return longest
