"""The Celery job engine, API side: jobs sent to workers anywhere that reach Redis.

The job table stays the service's record.  Submitting commits the row, then sends
the job's message (:data:`service.backends.celery_app.TASK_NAME`, task id = job id)
with its soft and hard time limits.  A monitor thread follows every unfinished job
in Redis (one round trip per sweep: as soon as a worker writes a state, which the
result backend publishes, and every ``poll_s`` in any case) and records in the table what
the workers did: a run started (``running``, its attempt and worker), an envelope
returned (the same outcomes, errors and judge as the embedded engine), a hard time
limit, a revoke.

A worker that vanished (killed, its machine off, its network cut) stops renewing its
heartbeat key; once that key has lapsed (``lease_s``), every unfinished job whose
owner it was is sent again (while the job has attempts left), long before Redis's
visibility timeout would give the message back.  A worker restarted under the same
name renews the same key, but with another start id than the one its jobs' owner
keys carry: those jobs belonged to the previous start, and are sent again at once.
A job committed but never sent (the API died in between) is sent by the next start.
Duplicates that this may create are harmless: a run that finds its job ended does
nothing.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Mapping
from typing import Any

import redis

from service.backends.celery_app import (
    JOB_KEYS_TTL_S,
    TASK_NAME,
    AuvplanCelery,
    cancelled_key,
    make_celery,
    owner_key,
    parse_owner,
    redis_client,
    worker_key,
)
from service.backends.embedded import CPU_LIMIT_DETAIL
from service.jobs import (
    CANCELLED,
    CANCELLED_ERROR,
    FAILED,
    SOLVE_FAILED,
    Job,
    JobBackend,
    JobStore,
    time_limit_error,
)

logger = logging.getLogger("service.jobs")

# A job committed this long ago and still not sent is sent by the monitor.
UNSENT_GRACE_S = 5.0


def _beat_start(beat: bytes | None) -> str | None:
    """The start id in a heartbeat's value (None if absent or unreadable)."""
    if beat is None:
        return None
    try:
        value = json.loads(beat)
    except ValueError:
        return None
    start = value.get("start") if isinstance(value, dict) else None
    return start if isinstance(start, str) else None


class CeleryBackend(JobBackend):
    """Jobs run by Celery workers on a Redis broker (see :class:`service.jobs.JobBackend`
    for the other parameters).

    Parameters
    ----------
    broker_url : str
        ``redis://host:port/db`` of the broker (and of the result backend, unless
        ``result_url``).
    lease_s : float
        A worker whose heartbeat is this old is lost (its jobs are sent again).
    hard_margin_s : float
        The hard time limit (SIGKILL of the pool process) is this far above the
        job's own limit, where a soft limit raises in the task.
    poll_s : float
        Period of the monitor's sweep of the unfinished jobs (it also sweeps as soon as
        a worker writes a job's state).
    """

    name = "celery"

    def __init__(
        self,
        store: JobStore,
        tasks: Mapping[str, str],
        *,
        broker_url: str,
        result_url: str | None = None,
        lease_s: float = 10.0,
        hard_margin_s: float = 10.0,
        poll_s: float = 0.25,
        **options: Any,
    ) -> None:
        super().__init__(store, tasks, **options)
        self.broker_url = broker_url
        self.result_url = result_url or broker_url
        self.lease_s = lease_s
        self.hard_margin_s = hard_margin_s
        self.poll_s = poll_s
        self.app: AuvplanCelery | None = None
        self._stopping = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._listener: threading.Thread | None = None
        self._started_at = 0.0
        self._reachable = False
        self._workers_alive = 0
        self._last_census = 0.0
        # (job, lost worker, when, why: "lapsed" heartbeat or "restarted" worker)
        self.redispatched: list[tuple[str, str, float, str]] = []

    # -- engine --------------------------------------------------------------

    def _start_engine(self) -> None:
        self.app = make_celery(
            self.broker_url,
            result_url=self.result_url,
            job_tasks=self.tasks,
            time_limit_s=self.time_limit_s,
            hard_margin_s=self.hard_margin_s,
        )
        self._started_at = time.time()
        self._stopping.clear()
        try:
            self._census()
        except Exception as exc:  # noqa: BLE001 - the API starts; /readyz says not ready
            logger.warning("Redis not reachable at start", extra={"error": str(exc)})
        self._thread = threading.Thread(target=self._monitor, daemon=True, name="auvplan-celery")
        self._thread.start()
        self._listener = threading.Thread(
            target=self._listen, daemon=True, name="auvplan-celery-events"
        )
        self._listener.start()

    def _stop_engine(self) -> None:
        self._stopping.set()
        self._wake.set()
        for thread in (self._thread, self._listener):
            if thread is not None:
                thread.join(timeout=10)
        self._thread = self._listener = None
        if self.app is not None:
            self.app.close()

    def _recover(self) -> None:
        """Nothing to do here: the monitor's first sweep follows every unfinished job,
        sends those never sent, and picks up what the workers finished meanwhile."""

    @property
    def _redis(self) -> Any:
        return redis_client(self.result_url)

    def _send(self, job: Job) -> None:
        assert self.app is not None
        self.app.send_task(
            TASK_NAME,
            args=[job.id, job.kind, job.request],
            kwargs={"max_runs": self.max_attempts if self.rerun_interrupted else 1},
            task_id=job.id,
            soft_time_limit=self.time_limit_s,
            time_limit=self.time_limit_s + self.hard_margin_s,
        )
        self.store.mark_dispatched(job.id)

    def _dispatch(self, job: Job) -> None:
        try:
            self._send(job)
        except Exception as exc:  # noqa: BLE001 - recorded; the monitor sends it later
            logger.warning("job not sent yet", extra={"job": job.id, "error": str(exc)})

    def _stop_run(self, job: Job) -> None:
        assert self.app is not None
        try:
            self._redis.set(cancelled_key(job.id), "1", ex=JOB_KEYS_TTL_S)
            # SIGKILL: a solver in compiled code ignores the default SIGTERM's handler
            self.app.control.revoke(job.id, terminate=True, signal="SIGKILL")
        except Exception as exc:  # noqa: BLE001 - the record says cancelled regardless
            logger.warning("cancel not broadcast", extra={"job": job.id, "error": str(exc)})

    def alive_workers(self) -> int:
        return self._workers_alive

    def ready(self) -> bool:
        return self.started and self._reachable

    # -- monitor -------------------------------------------------------------

    def _census(self) -> None:
        """Redis answers, and how many workers have a live heartbeat."""
        keys = list(self._redis.scan_iter(match=worker_key("*"), count=500))
        self._workers_alive = len(keys)
        self._reachable = True
        self._last_census = time.monotonic()

    def _listen(self) -> None:
        """Wake the monitor as soon as a worker writes a job's state: the result backend
        publishes every write on the key's channel, so a finished job is recorded within
        milliseconds, not at the next periodic sweep."""
        assert self.app is not None
        pattern = self.app.backend.get_key_for_task("*")
        while not self._stopping.is_set():
            pubsub = None
            try:
                pubsub = redis.Redis.from_url(self.result_url, socket_timeout=10).pubsub(
                    ignore_subscribe_messages=True
                )
                pubsub.psubscribe(pattern)
                while not self._stopping.is_set():
                    if pubsub.get_message(timeout=1.0) is not None:
                        self._wake.set()
            except Exception:  # noqa: BLE001 - Redis down: the periodic sweep goes on
                self._stopping.wait(1.0)
            finally:
                if pubsub is not None:
                    try:
                        pubsub.close()
                    except Exception:  # noqa: BLE001
                        pass

    def _monitor(self) -> None:
        while not self._stopping.is_set():
            self._wake.wait(self.poll_s)
            self._wake.clear()
            if self._stopping.is_set():
                return
            try:
                if time.monotonic() - self._last_census > 1.0:
                    self._census()
                self.sweep()
            except Exception as exc:  # noqa: BLE001 - Redis down: keep trying
                if self._reachable:
                    logger.warning("job monitor cannot reach Redis", extra={"error": str(exc)})
                self._reachable = False
                self._stopping.wait(1.0)

    def sweep(self) -> None:
        """One look at every unfinished job (also called by tests and the bench)."""
        assert self.app is not None
        jobs = self.store.unfinished_brief()
        if not jobs:
            return
        now = time.time()
        sent = [j for j in jobs if j.dispatched_at is not None]
        for job in jobs:
            if job.dispatched_at is None and now - job.created_at > UNSENT_GRACE_S:
                full = self.store.get(job.id)  # with its request
                if full is not None and not full.finished:
                    self._send(full)
        if not sent:
            return
        backend = self.app.backend
        metas = backend.mget([backend.get_key_for_task(j.id) for j in sent])
        owners = self._redis.mget([owner_key(j.id) for j in sent])
        lost_candidates: dict[str, list[tuple[Job, str | None]]] = {}
        for job, raw, owner in zip(sent, metas, owners, strict=True):
            meta = backend.decode_result(raw) if raw else None
            status = meta["status"] if meta else "PENDING"
            if status == "STARTED" and meta is not None:
                info = meta.get("result")
                run = int(info.get("run", 0)) if isinstance(info, dict) else 0
                # a run not seen yet (a lost run's stale STARTED has run == attempts)
                if run > job.attempts:
                    self.store.record_start(job.id, run, info.get("worker"))
                progress = info.get("progress") if isinstance(info, dict) else None
                if progress is not None and run >= job.attempts and progress != job.progress:
                    self.store.record_progress(job.id, progress)
            elif status == "SUCCESS" and meta is not None:
                self._record_envelope(job, meta.get("result"))
                continue
            elif status == "FAILURE" and meta is not None:
                self._record_failure(job, meta.get("result"))
                continue
            elif status == "REVOKED":
                self._finish(job.id, CANCELLED, error={**CANCELLED_ERROR, "field": None})
                continue
            if owner is not None:
                nodename, start = parse_owner(owner)
                lost_candidates.setdefault(nodename, []).append((job, start))
        if not lost_candidates:
            return
        nodenames = list(lost_candidates)
        beats = self._redis.mget([worker_key(n) for n in nodenames])
        for nodename, beat in zip(nodenames, beats, strict=True):
            alive_start = _beat_start(beat)
            for job, start in lost_candidates[nodename]:
                if beat is None:
                    self._lost(job, nodename, "lapsed")
                elif start is not None and alive_start != start:
                    # the name beats again, but from another start: the one that held
                    # the job is gone (a restarted container keeps its name)
                    self._lost(job, nodename, "restarted")

    def _lost(self, job: Job, nodename: str, reason: str = "lapsed") -> None:
        """``job``'s owner ``nodename`` has no heartbeat (``reason`` ``"lapsed"``) or was
        restarted since it took the job (``"restarted"``): send the job again."""
        current = self.store.get(job.id)  # with its request, to send it again
        if current is None or current.finished:
            return
        self._redis.delete(owner_key(job.id))
        if reason == "restarted":
            why = f"its worker {nodename} restarted while it held the job"
        else:
            why = f"its worker {nodename} stopped answering (no heartbeat for {self.lease_s:g} s)"
        if current.attempts > 0 and not self._interrupted(current, why):
            return
        self.store.requeue(job.id)
        logger.warning(
            "job sent again", extra={"job": job.id, "lost_worker": nodename, "why": reason}
        )
        self.redispatched.append((job.id, nodename, time.time(), reason))
        self._send(current)

    def _record_envelope(self, job: Job, envelope: Any) -> None:
        if not isinstance(envelope, dict):
            self._finish(
                job.id,
                FAILED,
                error={
                    "type": SOLVE_FAILED,
                    "detail": f"unreadable result: {envelope!r}"[:500],
                    "field": None,
                },
            )
            return
        run = int(envelope.get("run", 0))
        if run > job.attempts:
            self.store.record_start(job.id, run, envelope.get("worker"))
        outcome = str(envelope.get("outcome"))
        seconds = float(envelope.get("seconds", 0.0))
        if outcome in ("ok", "domain", "error"):
            self._finish_outcome(job, outcome, envelope.get("payload"), seconds)
        elif outcome == "time_limit":
            self._finish(job.id, FAILED, error=time_limit_error(self.time_limit_s), solve_s=seconds)
        elif outcome == "lost":
            detail = str((envelope.get("payload") or {}).get("detail", "worker lost"))
            self._finish(
                job.id,
                FAILED,
                error={"type": "/problems/interrupted", "detail": detail, "field": None},
            )
        else:
            detail = str((envelope.get("payload") or {}).get("detail", outcome))
            error = {"type": SOLVE_FAILED, "detail": detail, "field": None}
            self._finish(job.id, FAILED, error=error)

    def _record_failure(self, job: Job, exc: Any) -> None:
        """The task raised past its envelope: the hard time limit, or a worker's fault.
        ``exc`` is the exception the backend rebuilt (or its JSON form)."""
        if isinstance(exc, BaseException):
            exc_type, message = type(exc).__name__, str(exc)
        elif isinstance(exc, dict):
            exc_type, message = str(exc.get("exc_type", "")), str(exc.get("exc_message"))
        else:
            exc_type, message = "", str(exc)
        if exc_type == "TimeLimitExceeded":
            self._finish(job.id, FAILED, error=time_limit_error(self.time_limit_s))
            return
        if exc_type == "CpuTimeLimitExceeded":  # a FATROP solve past max_cpu_s
            error = {"type": "/problems/time-limit", "detail": CPU_LIMIT_DETAIL, "field": None}
            self._finish(job.id, FAILED, error=error)
            return
        detail = f"the worker failed on this job ({exc_type or 'error'}: {message})"[:2000]
        self._finish(job.id, FAILED, error={"type": SOLVE_FAILED, "detail": detail, "field": None})
