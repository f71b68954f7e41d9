"""The Celery application shared by the API and the workers, and the one task it runs.

Every job, whatever its kind, is one Celery task, :data:`TASK_NAME`, called with
``(job_id, kind, request)`` and the job id as its task id.  The worker resolves the
kind in its own registry of task functions (:func:`service.tasks.job_tasks`), so a
message names data, never code.  The task returns an envelope (JSON)::

    {"outcome": "ok" | "domain" | "error" | "time_limit" | "lost" | "unknown_kind",
     "payload": <result or error>, "run": 1, "worker": "name pid N", "seconds": 0.4}

Faults, and the settings that meet them:

- ``task_acks_late`` and ``task_reject_on_worker_lost``: a message is acknowledged
  when its task ends, and one whose pool process died is put back in the queue, so
  another process (or worker) runs it.  A task that keeps killing its process is
  stopped by the run counter (``max_runs``): past it, the task answers ``lost``.
  Except a death by ``SIGXCPU`` (:class:`JobRequest`): a FATROP solve past its
  ``max_cpu_s``, whose process the kernel ended, fails its job with a time limit.
- ``worker_prefetch_multiplier = 1``: a worker holds no more messages than it has
  free processes, so a long solve never sits on work another worker could do.
- Per message, a soft time limit at the job's limit (a Python exception) and a hard
  one ``hard_margin_s`` above it: the pool process is killed (SIGKILL), which stops
  a solver stuck in compiled code that no Python signal reaches.
- Idempotent by job id: a run that finds its job already ended (a result in the
  backend) or cancelled does nothing (``Ignore``), so a job that is delivered twice
  returns one result.
- The broker's ``visibility_timeout`` is above the longest job (twice the hard
  limit): Redis gives a message back only after it, which is the last resort for a
  vanished worker.  The API notices sooner: workers keep a heartbeat key with a
  lease (:mod:`service.backends.celery_worker`) and note which worker holds each job
  (its *owner* key, with the worker's start id); a job whose owner's heartbeat
  lapsed, or whose owner's name now beats with another start id (the worker was
  restarted under the same name), is sent again (:mod:`service.backends.celery_backend`).
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import redis
from billiard.einfo import ExceptionWithTraceback
from billiard.exceptions import WorkerLostError
from celery import Celery, Task
from celery.exceptions import Ignore, SoftTimeLimitExceeded
from celery.states import READY_STATES
from celery.worker.request import Request
from celery.worker.state import task_ready

from service.progress import progress_reporter
from service.solver_processes import execute

TASK_NAME = "auvplan.run_job"
KEY_PREFIX = "auvplan:"
# How long the bookkeeping keys of a job (owner, runs, cancelled) live in Redis.
JOB_KEYS_TTL_S = 7 * 86400


# This process's worker start: a random id drawn once per start of a worker's main
# process (and inherited by its forked pool processes).  A worker restarted under the
# same name (a container's pid 1 on the same hostname) is a new start: the jobs its
# previous start held are lost, although the name's heartbeat is alive again.
_start_id: str | None = None


def set_worker_start_id(start_id: str) -> None:
    """Record this worker's start id (the worker command, before the pool forks)."""
    global _start_id
    _start_id = start_id


def worker_start_id() -> str | None:
    """This worker's start id (None outside a worker)."""
    return _start_id


def owner_value(nodename: str, start_id: str | None) -> str:
    """The value of a job's owner key: the worker's name and its start."""
    return json.dumps({"worker": nodename, "start": start_id})


def parse_owner(raw: bytes | str) -> tuple[str, str | None]:
    """An owner key's value to ``(nodename, start id)``; a bare name (written before
    start ids) has no start."""
    text = raw.decode() if isinstance(raw, bytes) else raw
    try:
        value = json.loads(text)
    except ValueError:
        return text, None
    if not isinstance(value, dict) or not isinstance(value.get("worker"), str):
        return text, None
    start = value.get("start")
    return value["worker"], start if isinstance(start, str) else None


def worker_key(nodename: str) -> str:
    """A worker's heartbeat: present while the worker lives (it expires with the lease)."""
    return f"{KEY_PREFIX}worker:{nodename}"


def owner_key(job_id: str) -> str:
    """The worker that received or runs a job (its nodename)."""
    return f"{KEY_PREFIX}owner:{job_id}"


def runs_key(job_id: str) -> str:
    """Runs of a job started so far (INCR at each start)."""
    return f"{KEY_PREFIX}runs:{job_id}"


def cancelled_key(job_id: str) -> str:
    """Set when a client cancels a job: a late delivery of it does nothing."""
    return f"{KEY_PREFIX}cancelled:{job_id}"


def visibility_timeout_s(hard_limit_s: float) -> float:
    """The broker gives an unacknowledged message back after this: above the longest job."""
    return 2.0 * hard_limit_s + 60.0


class CpuTimeLimitExceeded(Exception):
    """A pool process was ended by the kernel's CPU-time limit (``SIGXCPU``): a FATROP
    solve ran past its ``max_cpu_s`` (:mod:`service.cpu_budget`)."""


class JobRequest(Request):  # type: ignore[misc]
    """A job's request in the worker's main process.  A pool process that died of
    ``SIGXCPU`` ran out of the CPU time its solve was given: that is the job's answer
    (a time limit), not a lost worker, so the job fails instead of running again."""

    def on_failure(
        self, exc_info: Any, send_failed_event: bool = True, return_ok: bool = False
    ) -> None:
        exc = exc_info.exception
        if isinstance(exc, ExceptionWithTraceback):
            exc = exc.exc
        if isinstance(exc, WorkerLostError) and "SIGXCPU" in str(exc):
            task_ready(self)
            self.task.backend.mark_as_failure(
                self.id, CpuTimeLimitExceeded(str(exc)), request=self._context
            )
            self.acknowledge()
            return
        super().on_failure(exc_info, send_failed_event=send_failed_event, return_ok=return_ok)


class AuvplanCelery(Celery):  # type: ignore[misc]
    """A Celery app that knows the job kinds its workers run."""

    job_tasks: dict[str, str]
    result_url: str


def make_celery(
    broker_url: str,
    *,
    result_url: str | None = None,
    job_tasks: dict[str, str] | None = None,
    time_limit_s: float = 300.0,
    hard_margin_s: float = 10.0,
    result_expires_s: float = 7 * 86400.0,
) -> AuvplanCelery:
    """The project's Celery app on a Redis broker (and result backend, by default the
    same Redis).  ``time_limit_s`` is the longest job's own limit: the visibility
    timeout is set from it (the API sends each job's limits with its message)."""
    backend_url = result_url or broker_url
    app = AuvplanCelery("auvplan", broker=broker_url, backend=backend_url, set_as_current=False)
    app.job_tasks = dict(job_tasks or {})
    app.result_url = backend_url
    visibility = visibility_timeout_s(time_limit_s + hard_margin_s)
    app.conf.update(
        task_serializer="json",
        result_serializer="json",
        accept_content=["json"],
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        task_acks_on_failure_or_timeout=True,  # a time limit fails the job, no re-run
        worker_prefetch_multiplier=1,
        task_track_started=False,  # the task reports STARTED itself, after its checks
        result_expires=int(result_expires_s),
        broker_transport_options={"visibility_timeout": visibility},
        result_backend_transport_options={"visibility_timeout": visibility},
        broker_connection_retry_on_startup=True,
        task_publish_retry_policy={"max_retries": 3, "interval_start": 0.2, "interval_step": 0.5},
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        task_default_queue="auvplan-jobs",
    )
    app.task(
        name=TASK_NAME, bind=True, acks_late=True, reject_on_worker_lost=True, Request=JobRequest
    )(run_job)
    return app


_redis_clients: dict[tuple[int, str], redis.Redis] = {}


def redis_client(url: str) -> redis.Redis:
    """One client per process and URL (a forked pool process makes its own)."""
    key = (os.getpid(), url)
    client = _redis_clients.get(key)
    if client is None:
        client = redis.Redis.from_url(url, socket_timeout=10, socket_connect_timeout=5)
        _redis_clients[key] = client
    return client


def run_job(
    self: Task, job_id: str, kind: str, request: dict[str, Any], max_runs: int = 2
) -> dict[str, Any]:
    """One run of job ``job_id`` (the task id) in a worker's pool process."""
    app: AuvplanCelery = self.app
    if self.backend.get_task_meta(job_id, cache=False)["status"] in READY_STATES:
        raise Ignore()  # delivered again after it ended: its one result stands
    nodename = str(self.request.hostname)
    where = f"{nodename} pid {os.getpid()}"
    pipe = redis_client(app.result_url).pipeline(transaction=False)  # one round trip
    pipe.exists(cancelled_key(job_id))
    pipe.set(owner_key(job_id), owner_value(nodename, worker_start_id()), ex=JOB_KEYS_TTL_S)
    pipe.incr(runs_key(job_id))
    pipe.expire(runs_key(job_id), JOB_KEYS_TTL_S)
    cancelled, _, runs, _ = pipe.execute()
    if cancelled:
        raise Ignore()  # (its run count and owner do not matter any more)
    run = int(runs)
    if run > max_runs:  # each earlier run killed its pool process: do not try again
        detail = f"the job's worker process was lost on each of its {max_runs} runs"
        lost = {"run": max_runs, "worker": where, "outcome": "lost"}
        return {**lost, "payload": {"detail": detail}, "seconds": 0.0}
    envelope: dict[str, Any] = {"run": run, "worker": where}
    self.update_state(task_id=job_id, state="STARTED", meta=envelope)
    path = app.job_tasks.get(kind)
    if path is None:
        detail = f"this worker ({nodename}) has no task for jobs of kind {kind!r}"
        return {
            **envelope,
            "outcome": "unknown_kind",
            "payload": {"detail": detail},
            "seconds": 0.0,
        }
    started = time.monotonic()

    def report(progress: dict[str, Any]) -> None:  # in the job's STARTED entry
        self.update_state(task_id=job_id, state="STARTED", meta={**envelope, "progress": progress})

    try:
        with progress_reporter(report):
            outcome, payload = execute(path, request, passthrough=(SoftTimeLimitExceeded,))
    except SoftTimeLimitExceeded:
        outcome, payload = "time_limit", None
    return {
        **envelope,
        "outcome": outcome,
        "payload": payload,
        "seconds": time.monotonic() - started,
    }
