"""Asynchronous jobs: a SQLite store and a pool of solver processes.

A job is acknowledged (``202``) only once its row is committed, so it survives a
restart of the server: at start-up, jobs still ``queued`` are queued again, and
jobs found ``running`` (the server died under them) are run again while they have
attempts left, or marked ``failed`` with the reason.

Solves run in worker processes (``spawn``ed, one per slot), never on the event
loop nor in the server's threads: one dispatcher thread per slot hands a job to
its process and watches it.  A job that exceeds its time limit, or is cancelled
while running, has its process killed and replaced, which is the only way to stop
a solver stuck in compiled code.  Tasks are named by ``"module:function"``; a task
takes the stored request (JSON) and returns the result (JSON), and raises an
exception with ``field`` and ``reason`` (``DomainError``, ``ModelError``) for a
request it cannot serve.
"""

from __future__ import annotations

import asyncio
import importlib
import json
import logging
import multiprocessing
import queue
import sqlite3
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from service.cpu_budget import CPU_LIMIT_EXIT_CODE

logger = logging.getLogger("service.jobs")

QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED = (
    "queued",
    "running",
    "succeeded",
    "failed",
    "cancelled",
)
STATES = (QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED)
FINISHED = frozenset({SUCCEEDED, FAILED, CANCELLED})

JSON = dict[str, Any]


@dataclass(frozen=True)
class Job:
    """One row of the store.  ``error`` is ``{"detail": str, "field": str | None}``."""

    id: str
    kind: str
    state: str
    request: JSON
    result: JSON | None
    error: JSON | None
    attempts: int
    created_at: float
    started_at: float | None
    finished_at: float | None

    @property
    def finished(self) -> bool:
        return self.state in FINISHED


# =============================================================================
# Store
# =============================================================================

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    state TEXT NOT NULL,
    request TEXT NOT NULL,
    result TEXT,
    error TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL
);
CREATE INDEX IF NOT EXISTS jobs_state ON jobs (state, created_at);
"""


def _loads(text: str | None) -> JSON | None:
    return None if text is None else dict(json.loads(text))


class JobStore:
    """Jobs in one SQLite file.  Thread-safe: one connection behind a lock, autocommit,
    WAL journal so a reader never waits for a solve to be written."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        try:
            self._db = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
        except sqlite3.OperationalError as exc:
            raise RuntimeError(
                f"cannot open the job store {path} ({exc}): is its directory writable?"
            ) from exc
        self._db.execute("PRAGMA synchronous=FULL")  # a 202 survives a power cut too
        self._db.executescript(_SCHEMA)

    @contextmanager
    def _cursor(self) -> Iterator[sqlite3.Cursor]:
        with self._lock:
            cur = self._db.cursor()
            try:
                yield cur
            finally:
                cur.close()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    @staticmethod
    def _row(row: tuple[Any, ...]) -> Job:
        return Job(
            id=row[0],
            kind=row[1],
            state=row[2],
            request=_loads(row[3]) or {},
            result=_loads(row[4]),
            error=_loads(row[5]),
            attempts=row[6],
            created_at=row[7],
            started_at=row[8],
            finished_at=row[9],
        )

    _COLUMNS = (
        "id, kind, state, request, result, error, attempts, created_at, started_at, finished_at"
    )

    def create(self, kind: str, request: JSON) -> Job:
        job_id = uuid.uuid4().hex
        with self._cursor() as cur:
            cur.execute(
                "INSERT INTO jobs (id, kind, state, request, created_at) VALUES (?, ?, ?, ?, ?)",
                (job_id, kind, QUEUED, json.dumps(request), time.time()),
            )
        job = self.get(job_id)
        assert job is not None
        return job

    def get(self, job_id: str) -> Job | None:
        with self._cursor() as cur:
            cur.execute(f"SELECT {self._COLUMNS} FROM jobs WHERE id = ?", (job_id,))
            row = cur.fetchone()
        return None if row is None else self._row(row)

    def unfinished(self) -> list[Job]:
        with self._cursor() as cur:
            cur.execute(
                f"SELECT {self._COLUMNS} FROM jobs WHERE state IN (?, ?) ORDER BY created_at",
                (QUEUED, RUNNING),
            )
            rows = cur.fetchall()
        return [self._row(r) for r in rows]

    def recent(self, kind: str, state: str | None = None, limit: int = 50) -> list[Job]:
        """The latest jobs of ``kind`` (newest first), of one state if given."""
        query = f"SELECT {self._COLUMNS} FROM jobs WHERE kind = ?"
        args: list[Any] = [kind]
        if state is not None:
            query += " AND state = ?"
            args.append(state)
        query += " ORDER BY created_at DESC LIMIT ?"
        args.append(limit)
        with self._cursor() as cur:
            cur.execute(query, args)
            rows = cur.fetchall()
        return [self._row(r) for r in rows]

    def counts(self) -> dict[str, int]:
        with self._cursor() as cur:
            cur.execute("SELECT state, COUNT(*) FROM jobs GROUP BY state")
            found = dict(cur.fetchall())
        return {s: int(found.get(s, 0)) for s in STATES}

    def purge(self, older_than_s: float) -> int:
        """Delete jobs that ended more than ``older_than_s`` ago; the number deleted."""
        with self._cursor() as cur:
            cur.execute(
                "DELETE FROM jobs WHERE state IN (?, ?, ?) AND finished_at < ?",
                (SUCCEEDED, FAILED, CANCELLED, time.time() - older_than_s),
            )
            return int(cur.rowcount)

    def mark_running(self, job_id: str) -> bool:
        """``queued`` -> ``running``, counting an attempt; False if it was not queued."""
        with self._cursor() as cur:
            cur.execute(
                "UPDATE jobs SET state = ?, attempts = attempts + 1, started_at = ? "
                "WHERE id = ? AND state = ?",
                (RUNNING, time.time(), job_id, QUEUED),
            )
            return cur.rowcount == 1

    def requeue(self, job_id: str) -> None:
        with self._cursor() as cur:
            cur.execute(
                "UPDATE jobs SET state = ?, started_at = NULL WHERE id = ? AND state = ?",
                (QUEUED, job_id, RUNNING),
            )

    def finish(
        self, job_id: str, state: str, *, result: JSON | None = None, error: JSON | None = None
    ) -> bool:
        """Record the end of a job that is still queued or running (a cancellation that
        came first wins); True if recorded."""
        assert state in FINISHED
        with self._cursor() as cur:
            cur.execute(
                "UPDATE jobs SET state = ?, result = ?, error = ?, finished_at = ? "
                "WHERE id = ? AND state IN (?, ?)",
                (
                    state,
                    None if result is None else json.dumps(result),
                    None if error is None else json.dumps(error),
                    time.time(),
                    job_id,
                    QUEUED,
                    RUNNING,
                ),
            )
            return cur.rowcount == 1


# =============================================================================
# Worker process
# =============================================================================


def resolve_task(path: str) -> Callable[[JSON], JSON]:
    """``"package.module:function"`` to the function."""
    module_name, _, name = path.partition(":")
    function: Callable[[JSON], JSON] = getattr(importlib.import_module(module_name), name)
    return function


def _worker_main(conn: Connection, tasks: Mapping[str, str]) -> None:
    """Loop of a solver process: receive ``(kind, request[, options])``, send
    ``(outcome, payload)``: ``("ok", result)``, ``("domain", {detail, field, reason})``
    or ``("error", {detail, field, traceback})``."""
    for path in tasks.values():  # import the solvers before the first job arrives
        try:
            resolve_task(path)
        except Exception:  # noqa: BLE001 - reported when a job of that kind runs
            pass
    while True:
        try:
            message = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if message is None:
            return
        kind, request, *rest = message
        options: JSON = rest[0] if rest else {}
        try:
            result = resolve_task(tasks[kind])(request, **options)
        except Exception as exc:  # noqa: BLE001 - every failure is reported to the job
            field = getattr(exc, "field", None)
            reason = getattr(exc, "reason", None)
            if reason is not None:
                detail = f"{field}: {reason}" if field else str(reason)
                conn.send(("domain", {"detail": detail, "field": field, "reason": str(reason)}))
            else:
                detail = f"{type(exc).__name__}: {exc}"[:2000]
                trace = traceback.format_exc()
                conn.send(("error", {"detail": detail, "field": None, "traceback": trace}))
        else:
            conn.send(("ok", result))


SOLVER_PROCESS_NAME = "auvplan-solver"  # a process of this name may be killed and replaced
CPU_LIMIT_DETAIL = (
    "the solve ran past its CPU-time limit (max_cpu_s) and the kernel stopped its process: "
    "FATROP has no time limit of its own, so the service bounds its process "
    "(service.cpu_budget); no iterate is returned (IPOPT stops at max_cpu_s with its last "
    "iterate)"
)


class _Slot:
    """One solver process and the pipe to it; restarted after a kill."""

    def __init__(self, tasks: Mapping[str, str]) -> None:
        self._tasks = dict(tasks)
        self._ctx = multiprocessing.get_context("spawn")
        self.process: multiprocessing.process.BaseProcess | None = None
        self.conn: Connection | None = None
        self.start()

    def start(self) -> None:
        parent, child = self._ctx.Pipe()
        self.process = self._ctx.Process(
            target=_worker_main, args=(child, self._tasks), daemon=True, name=SOLVER_PROCESS_NAME
        )
        self.process.start()
        child.close()
        self.conn = parent

    def kill(self) -> None:
        if self.process is not None and self.process.is_alive():
            self.process.kill()
        if self.process is not None:
            self.process.join(timeout=5)
        if self.conn is not None:
            self.conn.close()
        self.process, self.conn = None, None

    def restart(self) -> None:
        self.kill()
        self.start()

    def stop(self) -> None:
        if self.conn is not None and self.process is not None and self.process.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.process.join(timeout=2)
        self.kill()


# =============================================================================
# Manager
# =============================================================================

JobObserver = Callable[[Job, float], None]
# (kind, result) -> error of a job whose task returned but did not succeed, or None
OutcomeJudge = Callable[[str, JSON], JSON | None]


class JobManager:
    """Submits, runs, cancels and waits for jobs.

    Parameters
    ----------
    store : JobStore
    tasks : mapping of job kind to ``"module:function"``
    workers : int
        Solver processes (and dispatcher threads).
    time_limit_s : float
        Wall-clock limit of one run of a job, from when its process receives it.
    rerun_interrupted : bool
        At start-up, run again the jobs found running; else mark them failed.
    max_attempts : int
        Runs of one job across restarts before it is marked failed.
    on_finished : callable, optional
        ``(job, solve_seconds)`` after each job ends (metrics).
    judge : callable, optional
        ``(kind, result) -> error or None``: a task that returned a result may still
        fail its job (an infeasible refinement); the result is kept for diagnosis.
    retention_s : float, optional
        Finished jobs older than this are deleted at start-up (None: kept for ever).
    """

    def __init__(
        self,
        store: JobStore,
        tasks: Mapping[str, str],
        *,
        workers: int = 2,
        time_limit_s: float = 300.0,
        rerun_interrupted: bool = True,
        max_attempts: int = 2,
        on_finished: JobObserver | None = None,
        judge: OutcomeJudge | None = None,
        retention_s: float | None = None,
    ) -> None:
        self.store = store
        self.tasks = dict(tasks)
        self.workers = workers
        self.time_limit_s = time_limit_s
        self.rerun_interrupted = rerun_interrupted
        self.max_attempts = max_attempts
        self.on_finished = on_finished
        self.judge = judge
        self.retention_s = retention_s
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._cancel_requested: set[str] = set()
        self._lock = threading.Lock()
        self._waiters: dict[str, list[tuple[asyncio.AbstractEventLoop, asyncio.Event]]] = {}
        self._threads: list[threading.Thread] = []
        self._slots: list[_Slot] = []
        self._stopping = threading.Event()
        self.started = False

    # -- life cycle ----------------------------------------------------------

    def start(self) -> None:
        """Forget old finished jobs, recover the unfinished ones of an earlier run, start
        the solver processes."""
        if self.retention_s is not None:
            purged = self.store.purge(self.retention_s)
            if purged:
                logger.info("old jobs deleted", extra={"jobs": purged})
        self.recover()
        for k in range(self.workers):
            slot = _Slot(self.tasks)
            self._slots.append(slot)
            thread = threading.Thread(
                target=self._dispatch, args=(slot,), daemon=True, name=f"auvplan-jobs-{k}"
            )
            thread.start()
            self._threads.append(thread)
        self.started = True

    def recover(self) -> None:
        for job in self.store.unfinished():
            if job.state == RUNNING:
                if self.rerun_interrupted and job.attempts < self.max_attempts:
                    logger.warning("re-running job interrupted by a restart", extra={"job": job.id})
                    self.store.requeue(job.id)
                else:
                    reason = (
                        f"interrupted by a restart of the server while running "
                        f"(attempt {job.attempts} of {self.max_attempts})"
                    )
                    error = {"type": "/problems/interrupted", "detail": reason, "field": None}
                    self._finish(job.id, FAILED, error=error)
                    continue
            self._queue.put(job.id)

    def shutdown(self) -> None:
        """Stop the dispatchers and the solver processes.  Running jobs stay ``running``
        in the store and are recovered by the next start."""
        self._stopping.set()
        for _ in self._threads:
            self._queue.put(None)
        for slot in self._slots:
            slot.kill()
        for thread in self._threads:
            thread.join(timeout=5)
        self._threads.clear()
        self._slots.clear()
        self.started = False

    def alive_workers(self) -> int:
        return sum(1 for s in self._slots if s.process is not None and s.process.is_alive())

    # -- requests ------------------------------------------------------------

    def submit(self, kind: str, request: JSON) -> Job:
        if kind not in self.tasks:
            raise KeyError(kind)
        job = self.store.create(kind, request)
        self._queue.put(job.id)
        return job

    def get(self, job_id: str) -> Job | None:
        return self.store.get(job_id)

    def cancel(self, job_id: str) -> Job | None:
        """Cancel a queued or running job (a running one has its process killed)."""
        job = self.store.get(job_id)
        if job is None or job.finished:
            return job
        with self._lock:
            self._cancel_requested.add(job_id)
        self._finish(
            job_id,
            CANCELLED,
            error={"type": "/problems/cancelled", "detail": "cancelled by a client", "field": None},
        )
        return self.store.get(job_id)

    async def wait(self, job_id: str, timeout_s: float) -> Job | None:
        """The job once finished, or as it is after ``timeout_s``."""
        job = self.store.get(job_id)
        if job is None or job.finished or timeout_s <= 0:
            return job
        event = asyncio.Event()
        entry = (asyncio.get_running_loop(), event)
        with self._lock:
            self._waiters.setdefault(job_id, []).append(entry)
        try:
            job = self.store.get(job_id)  # it may have finished before we registered
            if job is not None and not job.finished:
                try:
                    await asyncio.wait_for(event.wait(), timeout_s)
                except TimeoutError:
                    pass
        finally:
            with self._lock:
                waiters = self._waiters.get(job_id, [])
                if entry in waiters:
                    waiters.remove(entry)
                if not waiters:
                    self._waiters.pop(job_id, None)
        return self.store.get(job_id)

    # -- internals -----------------------------------------------------------

    def _finish(
        self,
        job_id: str,
        state: str,
        *,
        result: JSON | None = None,
        error: JSON | None = None,
        solve_s: float = 0.0,
    ) -> None:
        if self.store.finish(job_id, state, result=result, error=error):
            job = self.store.get(job_id)
            if job is not None and self.on_finished is not None:
                try:
                    self.on_finished(job, solve_s)
                except Exception:  # noqa: BLE001 - metrics must not lose a job
                    logger.exception("job observer failed")
        with self._lock:
            waiters = self._waiters.pop(job_id, [])
        for loop, event in waiters:
            try:
                loop.call_soon_threadsafe(event.set)
            except RuntimeError:  # the waiting loop has closed
                pass

    def _judge(self, kind: str, result: JSON) -> JSON | None:
        if self.judge is None:
            return None
        try:
            return self.judge(kind, result)
        except Exception:  # noqa: BLE001 - a result is never lost to its judge
            logger.exception("job judge failed")
            return None

    def _cancelled(self, job_id: str) -> bool:
        with self._lock:
            return job_id in self._cancel_requested

    def _dispatch(self, slot: _Slot) -> None:
        while not self._stopping.is_set():
            job_id = self._queue.get()
            if job_id is None:
                return
            job = self.store.get(job_id)
            if job is None or not self.store.mark_running(job_id):
                with self._lock:  # cancelled while queued
                    self._cancel_requested.discard(job_id)
                continue
            try:
                self._run(slot, job)
            except Exception as exc:  # noqa: BLE001 - a job is never left running
                if self._stopping.is_set():
                    return
                logger.exception("dispatcher failed", extra={"job": job_id})
                self._finish(job_id, FAILED, error={"detail": f"internal error: {exc}"})
                slot.restart()
            finally:
                with self._lock:
                    self._cancel_requested.discard(job_id)

    def _run(self, slot: _Slot, job: Job) -> None:
        if slot.process is None or not slot.process.is_alive():
            slot.restart()
        assert slot.conn is not None and slot.process is not None
        started = time.monotonic()
        deadline = started + self.time_limit_s
        slot.conn.send((job.kind, job.request))
        while True:
            if self._stopping.is_set():
                return  # left running: the next start recovers it
            if self._cancelled(job.id):
                slot.restart()
                return  # cancel() has recorded the state
            if time.monotonic() > deadline:
                slot.restart()
                detail = f"time limit of {self.time_limit_s:g} s exceeded; the solve was stopped"
                self._finish(
                    job.id,
                    FAILED,
                    error={"type": "/problems/time-limit", "detail": detail, "field": None},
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
                if slot.process is not None:
                    slot.process.join(timeout=2)  # reaped, so that its exit code is known
                code = slot.process.exitcode if slot.process is not None else None
                slot.restart()
                died: JSON = {"detail": f"the solver process died (exit code {code})"}
                if code == CPU_LIMIT_EXIT_CODE:  # service.cpu_budget: a FATROP solve
                    died = {"type": "/problems/time-limit", "detail": CPU_LIMIT_DETAIL}
                self._finish(
                    job.id,
                    FAILED,
                    error={**died, "field": None},
                    solve_s=time.monotonic() - started,
                )
                return
            elapsed = time.monotonic() - started
            if outcome == "ok":
                error = self._judge(job.kind, payload)
                state = SUCCEEDED if error is None else FAILED
                self._finish(job.id, state, result=payload, error=error, solve_s=elapsed)
            else:
                trace = payload.pop("traceback", None)
                payload.pop("reason", None)
                if trace:
                    logger.error("job failed", extra={"job": job.id, "traceback": trace})
                self._finish(job.id, FAILED, error=payload, solve_s=elapsed)
            return
