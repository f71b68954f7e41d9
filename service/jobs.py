"""Asynchronous jobs: the service's own record of them, and the interface to the engines.

The record is a SQLite table (:class:`JobStore`) owned by the API process.  A job is
acknowledged (``202``) only once its row is committed, so it survives a restart of
the server.  Its states (queued, running, succeeded, failed, cancelled) and its
errors (the members of an RFC 9457 problem) are the same whichever engine runs it.

:class:`JobBackend` is the one interface the API and the CLI use: submit, get,
list, counts, cancel, wait, shut down.  Two engines implement it
(:mod:`service.backends`): ``embedded``, a pool of solver processes on this
machine (the default), and ``celery``, workers anywhere that reach a Redis broker.
A job kind names a task, ``"module:function"``, which takes the stored request
(JSON) and returns the result (JSON); nothing in an engine is specific to a kind.
"""

from __future__ import annotations

import asyncio
import json
import logging
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
    """One row of the store.  ``error`` is ``{"type": str, "detail": str, "field": str |
    None}``; ``worker`` names where the latest run ran (engine-specific, for operators);
    ``dispatched_at`` is when the job was handed to its engine's queue; ``owner`` is the
    SHA-256 hex digest of the API key that created it (None without keys), never the key."""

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
    worker: str | None = None
    dispatched_at: float | None = None
    progress: JSON | None = None
    owner: str | None = None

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
    finished_at REAL,
    worker TEXT,
    dispatched_at REAL,
    progress TEXT,
    owner TEXT
);
CREATE INDEX IF NOT EXISTS jobs_state ON jobs (state, created_at);
"""
# (the owner index is created after the added columns: an older store gains owner first)
_OWNER_INDEX = "CREATE INDEX IF NOT EXISTS jobs_owner ON jobs (owner, state)"
# Columns added since the first release, for stores created before them.
_ADDED_COLUMNS = {"worker": "TEXT", "dispatched_at": "REAL", "progress": "TEXT", "owner": "TEXT"}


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
        present = {row[1] for row in self._db.execute("PRAGMA table_info(jobs)")}
        for column, sql_type in _ADDED_COLUMNS.items():
            if column not in present:
                self._db.execute(f"ALTER TABLE jobs ADD COLUMN {column} {sql_type}")
        self._db.execute(_OWNER_INDEX)

    @contextmanager
    def _cursor(self, *, durable: bool = True) -> Iterator[sqlite3.Cursor]:
        """The connection, alone.  ``durable=False`` commits without waiting for the disk
        (``synchronous=NORMAL``): for bookkeeping that a power cut may lose harmlessly
        (when a job was sent, where it runs), never for a job's creation or its end."""
        with self._lock:
            cur = self._db.cursor()
            if not durable:
                cur.execute("PRAGMA synchronous=NORMAL")
            try:
                yield cur
            finally:
                if not durable:
                    cur.execute("PRAGMA synchronous=FULL")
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
            worker=row[10],
            dispatched_at=row[11],
            progress=_loads(row[12]),
            owner=row[13],
        )

    _COLUMNS = (
        "id, kind, state, request, result, error, attempts, created_at, started_at, finished_at, "
        "worker, dispatched_at, progress, owner"
    )

    def create(self, kind: str, request: JSON, owner: str | None = None) -> Job:
        """A new queued job of ``owner`` (an API key's digest, or None), committed."""
        job_id = uuid.uuid4().hex
        with self._cursor() as cur:
            cur.execute(
                "INSERT INTO jobs (id, kind, state, request, created_at, owner) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (job_id, kind, QUEUED, json.dumps(request), time.time(), owner),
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

    def unfinished_brief(self) -> list[Job]:
        """The unfinished jobs without their requests (``request`` is ``{}``): what a
        monitor that looks often needs, without parsing every request each time."""
        columns = self._COLUMNS.replace("request,", "NULL,")
        with self._cursor() as cur:
            cur.execute(
                f"SELECT {columns} FROM jobs WHERE state IN (?, ?) ORDER BY created_at",
                (QUEUED, RUNNING),
            )
            rows = cur.fetchall()
        return [self._row(r) for r in rows]

    def recent(
        self, kind: str, state: str | None = None, limit: int = 50, owner: str | None = None
    ) -> list[Job]:
        """The latest jobs of ``kind`` (newest first), of one state and one owner if given."""
        query = f"SELECT {self._COLUMNS} FROM jobs WHERE kind = ?"
        args: list[Any] = [kind]
        if owner is not None:
            query += " AND owner = ?"
            args.append(owner)
        if state is not None:
            query += " AND state = ?"
            args.append(state)
        query += " ORDER BY created_at DESC LIMIT ?"
        args.append(limit)
        with self._cursor() as cur:
            cur.execute(query, args)
            rows = cur.fetchall()
        return [self._row(r) for r in rows]

    def active(self, owner: str) -> int:
        """Jobs of ``owner`` queued or running (any kind): what its quota counts."""
        with self._cursor() as cur:
            cur.execute(
                "SELECT COUNT(*) FROM jobs WHERE owner = ? AND state IN (?, ?)",
                (owner, QUEUED, RUNNING),
            )
            return int(cur.fetchone()[0])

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

    def mark_running(self, job_id: str, worker: str | None = None) -> bool:
        """``queued`` -> ``running`` on ``worker``, counting an attempt; False if it was
        not queued."""
        with self._cursor() as cur:
            cur.execute(
                "UPDATE jobs SET state = ?, attempts = attempts + 1, started_at = ?, worker = ?, "
                "progress = NULL WHERE id = ? AND state = ?",
                (RUNNING, time.time(), worker, job_id, QUEUED),
            )
            return cur.rowcount == 1

    def record_start(self, job_id: str, attempt: int, worker: str | None) -> bool:
        """An engine reports run ``attempt`` (1, 2, ...) of an unfinished job started on
        ``worker``: ``running``, with ``attempts`` at least ``attempt``."""
        with self._cursor(durable=False) as cur:  # the engine tells again after a power cut
            cur.execute(
                "UPDATE jobs SET state = ?, progress = CASE WHEN ? > attempts THEN NULL "
                "ELSE progress END, attempts = MAX(attempts, ?), started_at = ?, "
                "worker = ? WHERE id = ? AND state IN (?, ?)",
                (RUNNING, attempt, attempt, time.time(), worker, job_id, QUEUED, RUNNING),
            )
            return cur.rowcount == 1

    def record_progress(self, job_id: str, progress: JSON) -> bool:
        """What a running job's task reports of its progress (kept once it ends: how far
        it got); False if the job is not running."""
        with self._cursor(durable=False) as cur:  # information: a power cut may lose it
            cur.execute(
                "UPDATE jobs SET progress = ? WHERE id = ? AND state = ?",
                (json.dumps(progress), job_id, RUNNING),
            )
            return cur.rowcount == 1

    def mark_dispatched(self, job_id: str) -> None:
        """The job's message is in its engine's queue (a restart need not send it again;
        if a power cut loses this, the job is sent twice, which is harmless)."""
        with self._cursor(durable=False) as cur:
            cur.execute("UPDATE jobs SET dispatched_at = ? WHERE id = ?", (time.time(), job_id))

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
# The interface the API talks to
# =============================================================================

JobObserver = Callable[[Job, float], None]
# (kind, result) -> error of a job whose task returned but did not succeed, or None
OutcomeJudge = Callable[[str, JSON], JSON | None]

CANCELLED_ERROR: JSON = {"type": "/problems/cancelled", "detail": "cancelled by a client"}
DOMAIN_ERROR = "/problems/domain-error"
SOLVE_FAILED = "/problems/solve-failed"
INTERNAL_ERROR = "/problems/internal-error"


def time_limit_error(limit_s: float) -> JSON:
    detail = f"time limit of {limit_s:g} s exceeded; the solve was stopped"
    return {"type": "/problems/time-limit", "detail": detail, "field": None}


class JobBackend:
    """Submits, cancels and waits for jobs recorded in a :class:`JobStore`; an engine
    (a subclass) runs them.

    Parameters
    ----------
    store : JobStore
    tasks : mapping of job kind to ``"module:function"``
    time_limit_s : float
        Wall-clock limit of one run of a job, from when a solver process receives it.
    rerun_interrupted : bool
        Run again the jobs whose run was interrupted (a restart of the server, a lost
        solver process or worker); else mark them failed.
    max_attempts : int
        Runs of one job before it is marked failed.
    on_finished : callable, optional
        ``(job, solve_seconds)`` after each job ends (metrics).
    judge : callable, optional
        ``(kind, result) -> error or None``: a task that returned a result may still
        fail its job (an infeasible refinement); the result is kept for diagnosis.
    retention_s : float, optional
        Finished jobs older than this are deleted at start-up (None: kept for ever).
    """

    #: the engine's name, as ``--jobs-backend`` spells it
    name = "abstract"

    def __init__(
        self,
        store: JobStore,
        tasks: Mapping[str, str],
        *,
        time_limit_s: float = 300.0,
        rerun_interrupted: bool = True,
        max_attempts: int = 2,
        on_finished: JobObserver | None = None,
        judge: OutcomeJudge | None = None,
        retention_s: float | None = None,
    ) -> None:
        self.store = store
        self.tasks = dict(tasks)
        self.time_limit_s = time_limit_s
        self.rerun_interrupted = rerun_interrupted
        self.max_attempts = max_attempts
        self.on_finished = on_finished
        self.judge = judge
        self.retention_s = retention_s
        self._lock = threading.Lock()
        self._waiters: dict[str, list[tuple[asyncio.AbstractEventLoop, asyncio.Event]]] = {}
        self.started = False

    # -- what an engine provides ---------------------------------------------

    def _start_engine(self) -> None:
        raise NotImplementedError

    def _stop_engine(self) -> None:
        raise NotImplementedError

    def _recover(self) -> None:
        """At start-up: hand the unfinished jobs of an earlier run to the engine."""
        raise NotImplementedError

    def _dispatch(self, job: Job) -> None:
        """Hand a new, committed job to the engine."""
        raise NotImplementedError

    def _stop_run(self, job: Job) -> None:
        """Stop the run of a job being cancelled (whatever it is doing)."""
        raise NotImplementedError

    def alive_workers(self) -> int:
        """Solver processes (embedded) or workers (celery) alive now."""
        raise NotImplementedError

    def ready(self) -> bool:
        """Whether submitted jobs will run: the engine is up and reachable."""
        raise NotImplementedError

    # -- life cycle ----------------------------------------------------------

    def start(self) -> None:
        """Forget old finished jobs, recover the unfinished ones of an earlier run, start
        the engine."""
        if self.retention_s is not None:
            purged = self.store.purge(self.retention_s)
            if purged:
                logger.info("old jobs deleted", extra={"jobs": purged})
        self._start_engine()
        self._recover()
        self.started = True

    def shutdown(self) -> None:
        """Stop this process's part of the engine.  Unfinished jobs stay in the store
        and are recovered by the next start."""
        self._stop_engine()
        self.started = False

    # -- requests ------------------------------------------------------------

    def submit(self, kind: str, request: JSON, owner: str | None = None) -> Job:
        """Record a job of ``owner`` (an API key's digest, or None; committed before this
        returns) and hand it to the engine."""
        if kind not in self.tasks:
            raise KeyError(kind)
        job = self.store.create(kind, request, owner)
        self._dispatch(job)
        return job

    def get(self, job_id: str) -> Job | None:
        return self.store.get(job_id)

    def list(
        self, kind: str, state: str | None = None, limit: int = 50, owner: str | None = None
    ) -> list[Job]:
        """The latest jobs of ``kind``, newest first; only ``owner``'s if given."""
        return self.store.recent(kind, state, limit, owner)

    def active(self, owner: str) -> int:
        """Jobs of ``owner`` queued or running."""
        return self.store.active(owner)

    def counts(self) -> dict[str, int]:
        """Jobs in the record by state."""
        return self.store.counts()

    def cancel(self, job_id: str) -> Job | None:
        """Cancel a queued or running job (a running one has its process killed)."""
        job = self.store.get(job_id)
        if job is None or job.finished:
            return job
        self._stop_run(job)
        self._finish(job_id, CANCELLED, error={**CANCELLED_ERROR, "field": None})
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

    # -- for the engines -----------------------------------------------------

    def _finish(
        self,
        job_id: str,
        state: str,
        *,
        result: JSON | None = None,
        error: JSON | None = None,
        solve_s: float = 0.0,
    ) -> bool:
        """Record the end of a job (the first end wins), tell the observer and wake the
        waiters; True if this call recorded it."""
        recorded = self.store.finish(job_id, state, result=result, error=error)
        if recorded:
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
        return recorded

    def _finish_outcome(self, job: Job, outcome: str, payload: Any, solve_s: float) -> None:
        """Record what a task did (:func:`service.solver_processes.execute`'s outcome)."""
        if outcome == "ok":
            error = self._judge(job.kind, payload)
            state = SUCCEEDED if error is None else FAILED
            self._finish(job.id, state, result=payload, error=error, solve_s=solve_s)
            return
        payload = dict(payload or {})
        trace = payload.pop("traceback", None)
        payload.pop("reason", None)
        if trace:
            logger.error("job failed", extra={"job": job.id, "traceback": trace})
        # the problem type and field of the synchronous answer to the same failure
        # (service.errors): a request the models refuse (``body.refine.trim_rpm``), or
        # a solver that failed on it
        from service.errors import domain_field

        payload["field"] = domain_field(payload.get("field"))
        payload.setdefault("type", DOMAIN_ERROR if outcome == "domain" else SOLVE_FAILED)
        self._finish(job.id, FAILED, error=payload, solve_s=solve_s)

    def _judge(self, kind: str, result: JSON) -> JSON | None:
        if self.judge is None:
            return None
        try:
            return self.judge(kind, result)
        except Exception:  # noqa: BLE001 - a result is never lost to its judge
            logger.exception("job judge failed")
            return None

    def _interrupted(self, job: Job, why: str) -> bool:
        """A run of ``job`` ended without an outcome (``why``): True if it should run
        again, else the job is failed with the reason."""
        if self.rerun_interrupted and job.attempts < self.max_attempts:
            logger.warning("re-running an interrupted job", extra={"job": job.id, "why": why})
            return True
        reason = f"{why} (attempt {job.attempts} of {self.max_attempts})"
        self._finish(
            job.id, FAILED, error={"type": "/problems/interrupted", "detail": reason, "field": None}
        )
        return False


# The interface's earlier name (code written before the Celery backend).
JobManager = JobBackend
