"""The routes every job kind shares: submit, list, get, cancel, wait, and exports.

:class:`JobRoutes` puts them on a router for one job kind of
:data:`service.registry.KINDS`: ``POST`` (202 with ``Location``; ``?wait=`` blocks
for a short job), ``GET`` (the latest jobs), ``GET /{job_id}`` (state, result, error;
``?wait=``), ``DELETE /{job_id}`` (cancel), and :meth:`JobRoutes.export` for a file
made from a finished job.  A new job kind needs one :class:`JobRoutes` and no copied
route (``docs/architecture.md``).

(No ``from __future__ import annotations`` here: FastAPI reads the routes' parameter
types from their annotations, and the request model of a kind is set on them at run
time.)
"""

import inspect
from collections.abc import Awaitable, Callable
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Path, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from pydantic import BaseModel

from service.auth import check_quota, visible
from service.deps import JobsDep, OwnerDep, SettingsDep
from service.errors import NOT_FOUND_RESPONSES, Conflict, NotFound, Problem
from service.jobs import Job, JobBackend
from service.registry import KINDS
from service.responses import SafeJSONResponse
from service.schemas.jobs import JobError, JobOut, JobState, JobSummary, job_fields
from service.settings import Settings

Responses = dict[int | str, dict[str, Any]]

Wait = Annotated[
    float,
    Query(ge=0, le=3600, description="block up to this many seconds for the job to end"),
]
JobId = Annotated[str, Path(max_length=64, description="the job's id")]

_PROBLEM_CONTENT: dict[str, Any] = {
    "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
}
CONFLICT: Responses = {
    409: {
        "model": Problem,
        "description": "the job is not in a state for this",
        "content": _PROBLEM_CONTENT,
    }
}
BUSY: Responses = {
    429: {"model": Problem, "description": "too many jobs queued", "content": _PROBLEM_CONTENT},
    503: {"model": Problem, "description": "job store not running", "content": _PROBLEM_CONTENT},
}
EXPORT: Responses = {**NOT_FOUND_RESPONSES, **CONFLICT}


def link_name(prefix: str, file_name: str) -> str:
    """The OpenAPI link name of an export: ``prefix`` and the file name's words."""
    return prefix + "".join(c for c in file_name.title() if c.isalnum())


def job_json(job: Job, url: str) -> dict[str, Any]:
    """The job resource as JSON (``result`` as stored), ``links.self`` its ``url``."""
    fields = job_fields(job, url)
    for key in ("created_at", "started_at", "finished_at"):
        value = fields[key]
        fields[key] = value.isoformat() if isinstance(value, datetime) else None
    error = fields["error"]
    fields["error"] = error.model_dump() if isinstance(error, JobError) else None
    return fields


class JobRoutes:
    """The shared routes of job kind ``kind`` on ``router``.

    Parameters
    ----------
    router : APIRouter
        The router the routes go on.
    kind : str
        A job kind of :data:`service.registry.KINDS` (its request and result models).
    path : str
        The jobs' path under the router's prefix (``""``: the router's own).
    noun : str
        What a job is called in messages ("refinement": "no refinement job ...").
    title : str
        What a job is called in summaries ("refined-survey").
    names : (str, str)
        The routes' names, singular and plural (``get_<singular>``,
        ``list_<plural>``, ...): they make the OpenAPI operation ids.
    links : str
        The prefix of the OpenAPI link names (``Get<links>``, ``Cancel<links>``).
    result_note : str
        How the job's summary names its result ("result (the survey)").
    """

    def __init__(
        self,
        router: APIRouter,
        kind: str,
        *,
        path: str,
        noun: str,
        title: str,
        names: tuple[str, str],
        links: str,
        result_note: str = "result",
    ) -> None:
        entry = KINDS[kind]
        assert entry.mode == "job", f"{kind} is not a job kind"
        self.router = router
        self.kind = kind
        self.request = entry.request
        generic: Any = JobOut  # parametrised by a model known at run time
        self.model: Any = generic[entry.response]
        self.path = path
        self.url = f"{router.prefix}{path}"
        self.noun = noun
        self.title = title
        self.names = names
        self.links = links
        self.result_note = result_note

    # -- helpers ----------------------------------------------------------------

    def job_url(self, job_id: str) -> str:
        return f"{self.url}/{job_id}"

    def response(self, job: Job, status_code: int = 200, **headers: str) -> Response:
        return SafeJSONResponse(
            job_json(job, self.job_url(job.id)), status_code=status_code, headers=headers or None
        )

    def job(self, jobs: JobBackend, job_id: str, owner: str | None) -> Job:
        """The job ``job_id`` of this kind if ``owner`` may see it (another key's job is
        not found, as one that does not exist: its id says nothing)."""
        job = jobs.get(job_id)
        if job is None or job.kind != self.kind or not visible(job, owner):
            raise NotFound(f"no {self.noun} job {job_id!r}", field="path.job_id")
        return job

    def link(self, path: str, method: str, description: str) -> dict[str, Any]:
        """An OpenAPI link from a 202 answer's id to the job's operation at ``path``."""
        pointer = self.url + "/{job_id}" + path
        return {
            "operationRef": "#/paths/"
            + pointer.replace("~", "~0").replace("/", "~1")
            + "/"
            + method,
            "parameters": {"job_id": "$response.body#/id"},
            "description": description,
        }

    def created_links(self, **more: dict[str, Any]) -> dict[str, Any]:
        """The 202 answer's links: get and cancel, and ``more``."""
        return {
            f"Get{self.links}": self.link("", "get", "read the job's state, result and error"),
            f"Cancel{self.links}": self.link("", "delete", "cancel the job"),
            **more,
        }

    async def submit(
        self,
        body: BaseModel,
        jobs: JobBackend,
        settings: Settings,
        owner: str | None,
        wait: float,
        check: Callable[[Any, Settings], None],
    ) -> Response:
        """Store a job of this kind (202, ``Location``) once ``check(body, settings)``
        (in a thread: it may solve a trim) and the owner's quota let it; with ``wait``
        block until it ends or the time passes (at most ``max_wait_s``)."""
        await run_in_threadpool(check, body, settings)
        await run_in_threadpool(check_quota, jobs, settings, owner)
        job = await run_in_threadpool(jobs.submit, self.kind, body.model_dump(mode="json"), owner)
        if wait > 0:
            job = await jobs.wait(job.id, min(wait, settings.max_wait_s)) or job
        return self.response(job, 202, location=self.job_url(job.id))

    # -- the routes -------------------------------------------------------------

    def add_create(
        self, check: Callable[[Any, Settings], None], *, summary: str, responses: Responses
    ) -> None:
        """``POST``: submit a job (``check`` refuses a request before it is stored)."""

        async def create(
            body: BaseModel, jobs: JobsDep, settings: SettingsDep, owner: OwnerDep, wait: Wait = 0.0
        ) -> Response:
            return await self.submit(body, jobs, settings, owner, wait, check)

        create.__annotations__["body"] = self.request  # the kind's request model
        self.router.post(
            self.path,
            status_code=202,
            response_model=self.model,
            summary=summary,
            responses=responses,
            name=f"create_{self.names[0]}",
        )(create)

    def add_routes(self) -> None:
        """``GET`` (the latest jobs), ``GET /{job_id}`` and ``DELETE /{job_id}``."""
        router = self.router

        async def list_jobs(
            jobs: JobsDep,
            owner: OwnerDep,
            state: Annotated[JobState | None, Query(description="only jobs in this state")] = None,
            limit: Annotated[int, Query(ge=1, le=500)] = 50,
        ) -> Response:
            found = await run_in_threadpool(jobs.list, self.kind, state, limit, owner)
            out = []
            for job in found:
                full = job_json(job, self.job_url(job.id))
                out.append({key: full[key] for key in JobSummary.model_fields})
            return SafeJSONResponse(out)

        async def get_job(
            job_id: JobId, jobs: JobsDep, settings: SettingsDep, owner: OwnerDep, wait: Wait = 0.0
        ) -> Response:
            job = await run_in_threadpool(self.job, jobs, job_id, owner)
            if wait > 0 and not job.finished:
                job = await jobs.wait(job.id, min(wait, settings.max_wait_s)) or job
            return self.response(job)

        async def cancel_job(job_id: JobId, jobs: JobsDep, owner: OwnerDep) -> Response:
            job = await run_in_threadpool(self.job, jobs, job_id, owner)
            if job.finished:
                raise Conflict(f"the job has already ended ({job.state})", field="path.job_id")
            cancelled = await run_in_threadpool(jobs.cancel, job.id)
            return self.response(cancelled or job)

        one, many = self.names
        router.get(
            self.path,
            response_model=list[JobSummary],
            summary=f"The latest {self.title} jobs, newest first (without their results)",
            name=f"list_{many}",
        )(list_jobs)
        router.get(
            f"{self.path}/{{job_id}}",
            response_model=self.model,
            summary=f"A {self.title} job: state, {self.result_note}, error",
            responses=NOT_FOUND_RESPONSES,
            name=f"get_{one}",
        )(get_job)
        router.delete(
            f"{self.path}/{{job_id}}",
            response_model=self.model,
            summary=f"Cancel a queued or running {self.title} job",
            responses={**NOT_FOUND_RESPONSES, **CONFLICT},
            name=f"cancel_{one}",
        )(cancel_job)

    def export(
        self, file_name: str, *, summary: str, responses: Responses, name: str
    ) -> Callable[[Callable[..., Awaitable[Response]]], None]:
        """A decorator: ``GET /{job_id}/<file_name>`` served by the decorated function,
        which takes the job first (found, visible) and then its own parameters (query
        parameters, dependencies) by keyword."""

        def decorator(render: Callable[..., Awaitable[Response]]) -> None:
            own = list(inspect.signature(render).parameters.values())[1:]

            async def route(
                job_id: str, jobs: JobBackend, owner: str | None, **kw: Any
            ) -> Response:
                job = await run_in_threadpool(self.job, jobs, job_id, owner)
                return await render(job, **kw)

            base = [
                inspect.Parameter(
                    "job_id", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=JobId
                ),
                inspect.Parameter(
                    "jobs", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=JobsDep
                ),
                inspect.Parameter(
                    "owner", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=OwnerDep
                ),
            ]
            hints = inspect.get_annotations(render, eval_str=True)
            params = [
                p.replace(
                    annotation=hints.get(p.name, p.annotation), kind=inspect.Parameter.KEYWORD_ONLY
                )
                for p in own
            ]
            # FastAPI reads a route's parameters from its signature: the job's, then the
            # renderer's own
            route.__dict__["__signature__"] = inspect.Signature(
                base + params, return_annotation=Response
            )
            self.router.get(
                f"{self.path}/{{job_id}}/{file_name}",
                response_class=Response,
                summary=summary,
                responses=responses,
                name=name,
            )(route)

        return decorator
