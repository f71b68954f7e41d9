"""The embedded job engine: a pool of solver processes on the API's own machine.

Nothing to install and nothing else to run: the default.  Solves run in worker
processes (``spawn``ed, one per slot), never on the event loop nor in the server's
threads: one dispatcher thread per slot hands a job to its process and watches it.
A job that exceeds its time limit, or is cancelled while running, has its process
killed and replaced, which is the only way to stop a solver stuck in compiled code.

A run that ends without an outcome (the server died under it, its solver process
died) is run again while the job has attempts left, else the job fails with the
reason; a process ended by the kernel's CPU-time limit (a FATROP solve past
``max_cpu_s``, :mod:`service.cpu_budget`) fails its job with the time-limit problem.

With ``warm_up``, each solver process loads (or compiles) the tracking kernels before
it takes its first job (:mod:`service.warm`), and :meth:`EmbeddedBackend.ready` is
false until all have.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Mapping
from typing import Any

from service.cpu_budget import CPU_LIMIT_EXIT_CODE
from service.jobs import (
    FAILED,
    INTERNAL_ERROR,
    RUNNING,
    Job,
    JobBackend,
    JobStore,
    time_limit_error,
)
from service.solver_processes import PROGRESS, Slot
from service.warm import WARM_UP, WARM_UP_KERNELS_TASK

logger = logging.getLogger("service.jobs")

CPU_LIMIT_DETAIL = (
    "the solve ran past its CPU-time limit (max_cpu_s) and the kernel stopped its process: "
    "FATROP has no time limit of its own, so the service bounds its process "
    "(service.cpu_budget); no iterate is returned (IPOPT stops at max_cpu_s with its last "
    "iterate)"
)


class EmbeddedBackend(JobBackend):
    """Jobs run in ``workers`` solver processes of this machine (see
    :class:`service.jobs.JobBackend` for the other parameters)."""

    name = "embedded"

    def __init__(
        self,
        store: JobStore,
        tasks: Mapping[str, str],
        *,
        workers: int = 2,
        warm_up: bool = False,
        **options: Any,
    ) -> None:
        super().__init__(store, tasks, **options)
        self.workers = workers
        self.warm_up = warm_up
        self._warmed = 0
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._cancel_requested: set[str] = set()
        self._threads: list[threading.Thread] = []
        self._slots: list[Slot] = []
        self._stopping = threading.Event()

    # -- engine --------------------------------------------------------------

    def _start_engine(self) -> None:
        self._stopping.clear()
        self._warmed = 0
        # the warm-up is a task of the processes, never a job kind a client may submit
        slot_tasks = {**self.tasks, WARM_UP: WARM_UP_KERNELS_TASK} if self.warm_up else self.tasks
        for k in range(self.workers):
            slot = Slot(slot_tasks)
            self._slots.append(slot)
            thread = threading.Thread(
                target=self._dispatcher, args=(slot,), daemon=True, name=f"auvplan-jobs-{k}"
            )
            thread.start()
            self._threads.append(thread)

    def _stop_engine(self) -> None:
        self._stopping.set()
        for _ in self._threads:
            self._queue.put(None)
        for slot in self._slots:
            slot.kill()
        for thread in self._threads:
            thread.join(timeout=5)
        self._threads.clear()
        self._slots.clear()

    def _recover(self) -> None:
        for job in self.store.unfinished():
            if job.state == RUNNING:
                if not self._interrupted(job, "interrupted by a restart of the server"):
                    continue
                self.store.requeue(job.id)
            self._queue.put(job.id)

    def _dispatch(self, job: Job) -> None:
        self.store.mark_dispatched(job.id)
        self._queue.put(job.id)

    def _stop_run(self, job: Job) -> None:
        with self._lock:
            self._cancel_requested.add(job.id)

    def alive_workers(self) -> int:
        return sum(1 for s in self._slots if s.alive())

    def ready(self) -> bool:
        warm = not self.warm_up or self.warmed()
        return self.started and warm and self.alive_workers() == self.workers

    def warmed(self) -> bool:
        """Every solver process has done its warm-up (or given up on it)."""
        with self._lock:
            return self._warmed >= self.workers

    def _warm(self, slot: Slot) -> None:
        """The slot's process loads the kernels before its first job (a failure is
        logged: the first job then pays for it)."""
        try:
            self._prepare(slot)
            assert slot.conn is not None
            slot.conn.send((WARM_UP, {}, {}))
            if slot.conn.poll(600.0):
                outcome, payload = slot.conn.recv()
                if outcome != "ok":
                    logger.warning("solver process not warmed", extra={"outcome": outcome})
        except Exception:  # noqa: BLE001 - a cold process still serves jobs
            logger.warning("solver process not warmed", exc_info=True)
        finally:
            with self._lock:
                self._warmed += 1

    # -- dispatchers ---------------------------------------------------------

    def _cancelled(self, job_id: str) -> bool:
        with self._lock:
            return job_id in self._cancel_requested

    def _dispatcher(self, slot: Slot) -> None:
        if self.warm_up:
            self._warm(slot)
        while not self._stopping.is_set():
            job_id = self._queue.get()
            if job_id is None:
                return
            job = self.store.get(job_id)
            if job is None or job.finished:
                continue
            try:
                self._prepare(slot)
                if not self.store.mark_running(job_id, self._where(slot)):
                    continue  # cancelled while queued
                self._run(slot, self.store.get(job_id) or job)
            except Exception as exc:  # noqa: BLE001 - a job is never left running
                if self._stopping.is_set():
                    return
                logger.exception("dispatcher failed", extra={"job": job_id})
                error = {"type": INTERNAL_ERROR, "detail": f"internal error: {exc}", "field": None}
                self._finish(job_id, FAILED, error=error)
                slot.restart()
            finally:
                with self._lock:
                    self._cancel_requested.discard(job_id)

    @staticmethod
    def _prepare(slot: Slot) -> None:
        """A live solver process that has imported its solvers."""
        if not slot.alive():
            slot.restart()
        if not slot.wait_ready():
            slot.restart()
            if not slot.wait_ready():
                raise RuntimeError("the solver process does not start")

    @staticmethod
    def _where(slot: Slot) -> str | None:
        process = slot.process
        return None if process is None else f"{process.name} pid {process.pid}"

    def _run(self, slot: Slot, job: Job) -> None:
        assert slot.conn is not None and slot.process is not None
        started = time.monotonic()
        deadline = started + self.time_limit_s
        slot.conn.send((job.kind, job.request, {}, True))  # with the task's progress
        while True:
            if self._stopping.is_set():
                return  # left running: the next start recovers it
            if self._cancelled(job.id):
                slot.restart()
                return  # cancel() has recorded the state
            if time.monotonic() > deadline:
                slot.restart()
                self._finish(
                    job.id,
                    FAILED,
                    error=time_limit_error(self.time_limit_s),
                    solve_s=time.monotonic() - started,
                )
                return
            try:
                ready = slot.conn.poll(0.05)
            except (EOFError, OSError):
                ready = True
            if not ready:
                continue
            try:
                outcome, payload = slot.conn.recv()
            except (EOFError, OSError):
                if self._stopping.is_set():
                    return
                self._died(slot, job, time.monotonic() - started)
                return
            if outcome == PROGRESS:
                self.store.record_progress(job.id, payload)
                continue
            self._finish_outcome(job, outcome, payload, time.monotonic() - started)
            return

    def _died(self, slot: Slot, job: Job, solve_s: float) -> None:
        """The solver process died mid-solve: a CPU-limit end fails the job; any other
        death (a kill, the OOM killer, a crash) runs it again while attempts remain."""
        if slot.process is not None:
            slot.process.join(timeout=2)  # reaped, so that its exit code is known
        code = slot.process.exitcode if slot.process is not None else None
        slot.restart()
        if code == CPU_LIMIT_EXIT_CODE:  # service.cpu_budget: a FATROP solve
            error = {"type": "/problems/time-limit", "detail": CPU_LIMIT_DETAIL, "field": None}
            self._finish(job.id, FAILED, error=error, solve_s=solve_s)
            return
        if self._interrupted(job, f"the solver process died (exit code {code})"):
            self.store.requeue(job.id)
            self._queue.put(job.id)
