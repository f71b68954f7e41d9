"""The solver processes' side of the registry: request JSON in, response JSON out.

Every kind of :data:`service.registry.KINDS` has one task, ``run_<kind>_task`` (its
:attr:`~service.registry.Kind.task`): :func:`run_kind`, which validates the request
with the kind's schema (it was valid at the HTTP layer: this is cheap, and nothing but
plain data crosses the process boundary), calls the use-case and returns
``model_dump(mode="json")``.  Domain errors propagate with their ``field`` and
``reason``; :mod:`service.pool` and the job engines carry them back.

:data:`JOB_TASKS` is the job engines' registry (every engine, the embedded pool or a
Celery worker, runs a job by looking its kind up there) and :func:`judge_result`
their judge; both are read off :data:`service.registry.KINDS`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from service.registry import KINDS, job_kinds, kind_of_task, resolve

JSON = dict[str, Any]

# Job kinds and the task each runs ("module:function", request JSON -> result JSON).
JOB_TASKS: dict[str, str] = job_kinds()


def job_tasks(extra: str | None = None) -> dict[str, str]:
    """The registry, plus the kinds of ``extra`` (``"module:MAPPING"``, a mapping of
    kind to ``"module:function"``; ``AUVPLAN_EXTRA_JOB_TASKS``)."""
    from service.solver_processes import resolve_task

    registry = dict(JOB_TASKS)
    if extra:
        more: Any = resolve_task(extra)
        registry.update({str(k): str(v) for k, v in dict(more).items()})
    return registry


def run_kind(kind: str, request: JSON, **options: Any) -> JSON:
    """The use-case of ``kind`` on ``request`` (JSON), its response as JSON.

    A kind with ``cpu_guard`` in a disposable solver process (embedded, or a Celery
    pool process) has FATROP, which has no time limit, bounded by the kernel (past
    ``max_cpu_s`` the process ends; its job fails with the time-limit problem and the
    process is replaced); a kind with ``progress`` reports each step done."""
    entry = KINDS[kind]
    if entry.cpu_guard:
        from service.solver_processes import is_disposable

        if is_disposable():
            from ocp.fatrop_guard import set_fatrop_guard
            from service.cpu_budget import process_cpu_budget

            set_fatrop_guard(process_cpu_budget)
    if entry.progress is not None:
        from service.progress import report_progress

        unit = entry.progress

        def progress(done: int, total: int) -> None:
            report_progress(done=done, total=total, unit=unit)

        options = {**options, "progress": progress}
    parsed = entry.request.model_validate(request)
    return entry.function()(parsed, **options).model_dump(mode="json")


def __getattr__(name: str) -> Callable[..., JSON]:
    """``run_<kind>_task``: :func:`run_kind` of that kind (its use-case's module
    imported now, so that a solver process that resolves its tasks while idle has its
    solvers loaded before the first request)."""
    kind = kind_of_task(name)
    if kind is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    resolve(kind.run)
    return functools.partial(run_kind, kind.name)


def judge_result(kind: str, result: JSON) -> JSON | None:
    """The error a finished job of ``kind`` fails with although its task returned (the
    result kept), or ``None``: it succeeded (or its kind has no judge)."""
    entry = KINDS.get(kind)
    if entry is None or entry.judge is None:
        return None
    judge: Callable[[JSON], JSON | None] = resolve(entry.judge)
    return judge(result)
