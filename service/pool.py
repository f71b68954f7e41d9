"""Synchronous solves (plans, surveys, decoupling analyses) off the event loop.

With ``plan_workers > 0`` they run in solver processes of their own (``spawn``ed,
the same loop as the job pool's, :mod:`service.solver_processes`), so that both
cores plan at once and the server's own process (the event loop, ``/healthz``)
never competes with them for the GIL.  A solve past its time limit has its process
killed and replaced: the limit frees the machine, not only the caller.  With
``plan_workers = 0`` they run in the server's thread pool (tests, and the
in-process baseline of the benchmark), where a time limit only stops the waiting.

A solve function takes the request as JSON and returns the response as JSON; the
request is validated again in the worker, cheaply, so that nothing but plain data
crosses the process boundary.  Errors that name a field (``DomainError``,
``ModelError``) cross it as data too: they do not pickle faithfully.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Any

from starlette.concurrency import run_in_threadpool

from service.errors import DomainFailure, LimitExceeded, ServiceError, TooManyJobs
from service.registry import solver_kinds
from service.solver_processes import Slot, execute

logger = logging.getLogger("service.pool")

JSON = dict[str, Any]

# Solve functions by name, "module:function", each JSON -> JSON: the sync kinds of the
# registry (service.registry.KINDS).
SOLVES: dict[str, str] = solver_kinds()


class SolveFailed(ServiceError):
    """The library failed on a valid request: answered 422, logged with its traceback."""

    title = "Solve failed"
    type = "/problems/solve-failed"


class SolvePool:
    """Runs solve functions in ``workers`` processes, or in threads (``workers = 0``)."""

    def __init__(self, workers: int, solves: dict[str, str] | None = None) -> None:
        self.workers = workers
        self.solves = dict(SOLVES if solves is None else solves)
        self._slots: list[Slot] = []
        self._free: asyncio.Queue[Slot] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    def start(self) -> None:
        """Start the solver processes (they import the solvers while idle); call from
        the event loop that will serve the requests."""
        if self.workers == 0:
            return
        self._loop = asyncio.get_running_loop()
        self._free = asyncio.Queue()
        for _ in range(self.workers):
            slot = Slot(self.solves)
            self._slots.append(slot)
            self._free.put_nowait(slot)

    def shutdown(self) -> None:
        for slot in self._slots:
            slot.kill()
        self._slots.clear()
        self._free = None

    def alive(self) -> int:
        return sum(1 for s in self._slots if s.process is not None and s.process.is_alive())

    def _release(self, slot: Slot) -> None:
        free = self._free
        if free is not None and self._loop is not None:
            self._loop.call_soon_threadsafe(free.put_nowait, slot)

    def _exchange(
        self, slot: Slot, name: str, request: JSON, options: JSON, timeout_s: float | None
    ) -> tuple[str, Any]:
        """In a thread: one solve on ``slot``, which is released here, whatever happens
        to the request that asked for it."""
        try:
            if slot.process is None or not slot.process.is_alive():
                slot.restart()
            if not slot.wait_ready(timeout_s if timeout_s is not None else 120.0):
                # still starting (it replaces one stopped at its time limit): no solver
                # was free in time, which is not this request's fault
                slot.restart()
                return "busy", None
            assert slot.conn is not None
            slot.conn.send((name, request, options))
            if not slot.conn.poll(timeout_s):
                slot.restart()  # the only way to stop a solver stuck in compiled code
                return "timeout", None
            try:
                outcome, payload = slot.conn.recv()
            except (EOFError, OSError):
                code = slot.process.exitcode if slot.process is not None else None
                slot.restart()
                return "died", code
            return str(outcome), payload
        finally:
            self._release(slot)

    async def run(
        self, name: str, request: JSON, *, timeout_s: float | None = None, **options: Any
    ) -> JSON:
        """The response of solve ``name``; a domain error raises :class:`DomainFailure`."""
        started = time.monotonic()
        if self.workers == 0:
            try:
                call = run_in_threadpool(execute, self.solves[name], request, options)
                outcome, payload = await asyncio.wait_for(call, timeout_s)
            except TimeoutError:
                outcome, payload = "timeout", None
        else:
            if self._free is None:
                raise TooManyJobs("the solver processes are not running")
            try:
                slot = await asyncio.wait_for(self._free.get(), timeout_s)
            except TimeoutError as exc:
                raise TooManyJobs(
                    f"no solver process became free within {timeout_s:g} s; retry later"
                ) from exc
            remaining = None
            if timeout_s is not None:
                remaining = max(timeout_s - (time.monotonic() - started), 0.01)
            outcome, payload = await run_in_threadpool(
                self._exchange, slot, name, request, options, remaining
            )
        return self._result(name, outcome, payload, timeout_s)

    @staticmethod
    def _result(name: str, outcome: str, payload: Any, timeout_s: float | None) -> JSON:
        if outcome == "ok":
            result: JSON = payload
            return result
        if outcome == "domain":
            raise DomainFailure(payload.get("field") or "", str(payload.get("reason")))
        if outcome == "timeout":
            raise LimitExceeded(
                f"the solve exceeded the time limit of {timeout_s:g} s; "
                "ask for a smaller problem (segment_budget, samples, legs)"
            )
        if outcome == "busy":
            raise TooManyJobs(
                f"no solver process was ready within {timeout_s:g} s (one was restarting); "
                "retry later"
            )
        if outcome == "died":
            logger.error("solver process died", extra={"solve": name, "exit_code": payload})
            raise SolveFailed(f"the solver process died on this request (exit code {payload})")
        logger.error("solve failed", extra={"solve": name, "traceback": payload.get("traceback")})
        raise SolveFailed(
            f"the solver could not serve this request ({payload.get('detail')}); "
            "check the inputs for extreme values"
        )
