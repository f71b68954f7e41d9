"""Synchronous solves (plans, surveys, decoupling analyses) off the event loop.

With ``plan_workers > 0`` they run in a pool of ``spawn``ed processes, so that both
cores plan at once and the server's own process (the event loop, ``/healthz``)
never competes with them for the GIL; with ``plan_workers = 0`` they run in the
server's thread pool (tests, and the in-process baseline of the benchmark).

A solve function takes the request as JSON and returns the response as JSON;
the request is validated again in the worker, cheaply, so that nothing but plain
data crosses the process boundary.  Errors that name a field (``DomainError``,
``ModelError``) cross it as data too: they do not pickle faithfully.
"""

from __future__ import annotations

import asyncio
import importlib
import logging
import multiprocessing
import threading
import traceback
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from starlette.concurrency import run_in_threadpool

from service.errors import DomainFailure, LimitExceeded, ServiceError, Unavailable

logger = logging.getLogger("service.pool")

JSON = dict[str, Any]

# Solve functions by name, "module:function", each JSON -> JSON.
SOLVES: dict[str, str] = {
    "plan": "service.tasks:run_plan_task",
    "survey": "service.tasks:run_survey_task",
    "decoupling": "service.tasks:run_decoupling_task",
}


def _resolve(path: str) -> Callable[..., JSON]:
    module, _, name = path.partition(":")
    function: Callable[..., JSON] = getattr(importlib.import_module(module), name)
    return function


def _warm_up() -> None:
    for path in SOLVES.values():
        try:
            _resolve(path)
        except Exception:  # noqa: BLE001 - reported when that solve is asked for
            pass


def _call(path: str, request: JSON, options: JSON) -> tuple[str, Any]:
    """Run in a worker: ``("ok", response)``, ``("field", (field, reason))``,
    ``("service", ...)`` or ``("failed", (message, traceback))``."""
    try:
        return "ok", _resolve(path)(request, **options)
    except Exception as exc:  # noqa: BLE001 - classified for the parent
        reason = getattr(exc, "reason", None)
        if reason is not None:
            return "field", (getattr(exc, "field", None), str(reason))
        if isinstance(exc, ServiceError):
            return "service", (exc.field, exc.detail, exc.status)
        return "failed", (f"{type(exc).__name__}: {exc}"[:500], traceback.format_exc())


class SolveFailed(ServiceError):
    """The library failed on a valid request: answered 422, logged with its traceback."""

    title = "Solve failed"
    type = "/problems/solve-failed"


class SolvePool:
    """Runs solve functions in processes (``workers > 0``) or threads (``workers = 0``)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._lock = threading.Lock()
        self._executor: ProcessPoolExecutor | None = None

    def _pool(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(
                    max_workers=self.workers,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=_warm_up,
                )
            return self._executor

    def start(self) -> None:
        """Start the worker processes now (they import the solvers while idle)."""
        if self.workers > 0:
            pool = self._pool()
            for _ in range(self.workers):
                pool.submit(_warm_up)

    def shutdown(self) -> None:
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is not None:
            # The executor's own shutdown waits for running solves, or (wait=False)
            # may leave its workers behind when the server exits: stop them here.
            processes = list(getattr(executor, "_processes", {}).values())
            executor.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                if process.is_alive():
                    process.terminate()
            for process in processes:
                process.join(timeout=5)

    async def run(
        self, name: str, request: JSON, *, timeout_s: float | None = None, **options: Any
    ) -> JSON:
        """The response of solve ``name``; a domain error raises :class:`DomainFailure`."""
        path = SOLVES[name]
        try:
            if self.workers == 0:
                call = run_in_threadpool(_call, path, request, options)
                outcome, payload = await asyncio.wait_for(call, timeout_s)
            else:
                future: Future[tuple[str, Any]] = self._pool().submit(_call, path, request, options)
                outcome, payload = await asyncio.wait_for(asyncio.wrap_future(future), timeout_s)
        except TimeoutError as exc:
            raise LimitExceeded(
                f"the solve exceeded the time limit of {timeout_s:g} s; "
                "ask for a smaller problem (segment_budget, samples, legs)"
            ) from exc
        except BrokenProcessPool as exc:
            self.shutdown()  # a worker died (killed, out of memory): start afresh
            raise Unavailable("a solver process died; the request can be retried") from exc
        if outcome == "field":
            field, reason = payload
            raise DomainFailure(field, reason)
        if outcome == "service":
            field, detail, status = payload
            raise ServiceError(detail, field, status)
        if outcome == "failed":
            message, trace = payload
            logger.error("solve failed", extra={"solve": name, "traceback": trace})
            raise SolveFailed(
                f"the solver could not serve this request ({message}); "
                "check the inputs for extreme values"
            )
        result: JSON = payload
        return result
