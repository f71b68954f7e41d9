"""The job resource (``/v1/refinements/{id}``): ``id``, ``state``, ``result``, ``error``."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, Generic, Literal, TypeVar

from pydantic import BaseModel, Field

from service.jobs import Job

JobState = Literal["queued", "running", "succeeded", "failed", "cancelled"]
ResultT = TypeVar("ResultT")


class JobError(BaseModel):
    """Why a job failed or was cancelled, as the members of an RFC 9457 problem."""

    type: str = Field(default="about:blank", description="kind of problem")
    detail: str = Field(description="why the job failed or was cancelled")
    field: str | None = Field(default=None, description="offending request field, if any")


class JobOut(BaseModel, Generic[ResultT]):
    """An asynchronous job.  ``result`` is set once ``succeeded``; ``error`` once
    ``failed`` or ``cancelled``."""

    id: str = Field(examples=["3f2c9a6e0b9d4b1c8e7f6a5d4c3b2a10"])
    kind: str = Field(examples=["refinement"])
    state: JobState
    attempts: int = Field(description="runs started (a restart may run a job again)")
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    result: ResultT | None = None
    error: JobError | None = None
    progress: dict[str, Any] | None = Field(
        None,
        description="how far the job has got, as its task reports it (a refined survey: "
        "done, total, unit); null until a report, kept once the job ends",
        examples=[{"done": 2, "total": 3, "unit": "turn-arounds"}],
    )
    links: dict[str, str] = Field(default_factory=dict, examples=[{"self": "/v1/refinements/…"}])


class JobSummary(BaseModel):
    """A job without its request and result (``links.self`` reads the whole job)."""

    id: str
    kind: str
    state: JobState
    attempts: int
    created_at: datetime
    finished_at: datetime | None = None
    error: JobError | None = None
    links: dict[str, str] = Field(default_factory=dict)


def _time(seconds: float | None) -> datetime | None:
    return None if seconds is None else datetime.fromtimestamp(seconds, tz=UTC)


def job_fields(job: Job, self_url: str) -> dict[str, object]:
    """The fields of :class:`JobOut` for a stored job (``result`` still JSON)."""
    error = None
    if job.error is not None:
        error = JobError(
            type=str(job.error.get("type") or "about:blank"),
            detail=str(job.error.get("detail", "")),
            field=job.error.get("field"),
        )
    return {
        "id": job.id,
        "kind": job.kind,
        "state": job.state,
        "attempts": job.attempts,
        "created_at": _time(job.created_at),
        "started_at": _time(job.started_at),
        "finished_at": _time(job.finished_at),
        "result": job.result,
        "error": error,
        "progress": job.progress,
        "links": {"self": self_url},
    }
