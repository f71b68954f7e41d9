"""One contract, both job engines: the same states, errors and guarantees whether a
job runs in the embedded solver processes or on Celery workers (a real Redis and two
real workers, started here; the Celery half is ``slow``)."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from service.backends.embedded import EmbeddedBackend
from service.jobs import CANCELLED, FAILED, QUEUED, RUNNING, SUCCEEDED, Job, JobBackend, JobStore
from tests.service.celery_cluster import Cluster, needs_redis, pid_alive, worker_of
from tests.service.job_tasks import TASKS


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    cluster = Cluster(tmp_path_factory.mktemp("celery")).start()
    try:
        yield cluster
    finally:
        cluster.stop()


class Engine:
    """Builds backends of one kind over a store; ``capacity`` jobs run at once."""

    def __init__(self, kind: str, request: pytest.FixtureRequest) -> None:
        self.kind = kind
        self.capacity = 1
        self.cluster: Cluster | None = None
        if kind == "celery":
            self.cluster = request.getfixturevalue("cluster")
            self.cluster.ensure()
            self.capacity = len(self.cluster.workers)
        self.started: list[JobBackend] = []

    def backend(self, store: JobStore, **options: Any) -> JobBackend:
        backend: JobBackend
        if self.kind == "celery":
            from service.backends.celery_backend import CeleryBackend

            assert self.cluster is not None
            backend = CeleryBackend(
                store, TASKS, broker_url=self.cluster.url, lease_s=3.0, **options
            )
        else:
            backend = EmbeddedBackend(store, TASKS, workers=1, **options)
        backend.start()
        self.started.append(backend)
        return backend

    def close(self) -> None:
        for backend in self.started:
            if backend.started:  # free the workers for the next test
                for job in backend.store.unfinished():
                    backend.cancel(job.id)
                backend.shutdown()


@pytest.fixture(params=["embedded", pytest.param("celery", marks=[pytest.mark.slow, needs_redis])])
def engine(request: pytest.FixtureRequest) -> Iterator[Engine]:
    engine = Engine(request.param, request)
    try:
        yield engine
    finally:
        engine.close()


@pytest.fixture
def store(tmp_path: Path) -> JobStore:
    return JobStore(tmp_path / "jobs.sqlite3")


def wait_state(backend: JobBackend, job_id: str, states: set[str], timeout_s: float = 60) -> Job:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = backend.get(job_id)
        assert job is not None
        if job.state in states:
            return job
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} never reached {states}: {backend.get(job_id)}")


DONE = {SUCCEEDED, FAILED, CANCELLED}


def test_a_job_runs_in_another_process_and_succeeds(engine: Engine, store: JobStore) -> None:
    import os

    backend = engine.backend(store)
    job = backend.submit("echo", {"n": 3, "x": [1.5, None]})
    assert job.state == QUEUED and store.get(job.id) is not None  # recorded at once
    done = wait_state(backend, job.id, DONE)
    assert done.state == SUCCEEDED and done.error is None
    assert done.result is not None and done.result["echo"] == {"n": 3, "x": [1.5, None]}
    assert done.result["pid"] != os.getpid()
    assert done.attempts == 1 and done.started_at is not None and done.finished_at is not None
    assert worker_of(done.worker)[1] == done.result["pid"]  # the record names the process
    assert backend.counts()[SUCCEEDED] == 1
    assert [j.id for j in backend.list("echo")] == [job.id]


def test_a_running_job_reports_its_progress(
    engine: Engine, store: JobStore, tmp_path: Path
) -> None:
    """What the task reports (service.progress) is in the record while the job runs,
    and the last report stays once it ends."""
    backend = engine.backend(store)
    release = tmp_path / "release"
    job = backend.submit("progress_then_wait", {"release": str(release)})
    assert job.progress is None
    deadline = time.monotonic() + 60
    while (seen := backend.get(job.id)) is not None and seen.progress is None:
        assert time.monotonic() < deadline, seen
        time.sleep(0.02)
    assert seen is not None and seen.state == RUNNING  # the task waits for the release
    assert seen.progress == {"done": 1, "total": 2, "unit": "steps"}
    release.touch()
    done = wait_state(backend, job.id, DONE)
    assert done.state == SUCCEEDED and done.result == {"released": True}
    # the last report before the end (a report racing the end may be left out)
    assert done.progress in (
        {"done": 1, "total": 2, "unit": "steps"},
        {"done": 2, "total": 2, "unit": "steps"},
    )


def test_domain_errors_and_crashes_fail_the_job_with_the_reason(
    engine: Engine, store: JobStore
) -> None:
    backend = engine.backend(store, max_attempts=2)
    bad = backend.submit("domain_failure", {})
    failed = wait_state(backend, bad.id, DONE)
    assert failed.state == FAILED and failed.error is not None
    # the problem a synchronous answer would be: its type, the field in the body
    assert failed.error["type"] == "/problems/domain-error"
    assert failed.error["field"] == "body.horizon_s"
    assert "not reachable" in failed.error["detail"]
    assert failed.attempts == 1  # a domain error is an answer: never run again

    # a task that raises (a library bug): failed as a solve that failed, with the reason
    tripped = wait_state(backend, backend.submit("raises", {}).id, DONE)
    assert tripped.state == FAILED and tripped.error is not None
    assert tripped.error["type"] == "/problems/solve-failed"
    assert "tripped over its own feet" in tripped.error["detail"]
    assert "Traceback" not in tripped.error["detail"]

    # a task that kills its process: run again once (max_attempts 2), then failed
    crashed = backend.submit("crash", {})
    job = wait_state(backend, crashed.id, DONE, timeout_s=90)
    assert job.state == FAILED and job.error is not None, job
    assert job.error["type"] == "/problems/interrupted"
    assert job.attempts == 2
    after = backend.submit("echo", {})  # the lost process was replaced
    assert wait_state(backend, after.id, DONE).state == SUCCEEDED


def test_the_time_limit_stops_the_solve(engine: Engine, store: JobStore) -> None:
    backend = engine.backend(store, time_limit_s=1.0)
    job = backend.submit("sleep", {"seconds": 60})
    failed = wait_state(backend, job.id, DONE, timeout_s=45)  # long before the 60 s sleep
    assert failed.state == FAILED and failed.error is not None
    assert failed.error["type"] == "/problems/time-limit"
    assert "time limit of 1 s" in failed.error["detail"]
    after = backend.submit("echo", {})
    assert wait_state(backend, after.id, DONE).state == SUCCEEDED


def test_cancel_ends_running_and_queued_jobs(engine: Engine, store: JobStore) -> None:
    backend = engine.backend(store)
    running = [backend.submit("sleep", {"seconds": 60}) for _ in range(engine.capacity)]
    queued = backend.submit("echo", {})
    started = [wait_state(backend, j.id, {RUNNING}) for j in running]
    assert backend.get(queued.id).state == QUEUED  # type: ignore[union-attr]
    cancelled = backend.cancel(queued.id)
    assert cancelled is not None and cancelled.state == CANCELLED
    assert cancelled.error is not None and cancelled.error["type"] == "/problems/cancelled"
    pids = [worker_of(j.worker)[1] for j in started]
    for job in started:
        out = backend.cancel(job.id)
        assert out is not None and out.state == CANCELLED
    # the processes that ran them are killed (and replaced): nothing sleeps on
    deadline = time.monotonic() + 30
    while any(pid_alive(p) for p in pids):
        assert time.monotonic() < deadline, "a cancelled job's process still runs"
        time.sleep(0.05)
    after = backend.submit("echo", {})
    assert wait_state(backend, after.id, DONE).state == SUCCEEDED
    final = backend.get(queued.id)
    assert final is not None and final.state == CANCELLED and final.attempts == 0  # never ran
    assert all(backend.get(j.id).state == CANCELLED for j in running)  # type: ignore[union-attr]


def test_wait_returns_when_the_job_finishes(engine: Engine, store: JobStore) -> None:
    backend = engine.backend(store)
    job = backend.submit("sleep", {"seconds": 0.5})

    async def main() -> tuple[str, str]:
        early = await backend.wait(job.id, 0.01)
        late = await backend.wait(job.id, 30)
        assert early is not None and late is not None
        return early.state, late.state

    early, late = asyncio.run(main())
    assert early in (QUEUED, RUNNING) and late == SUCCEEDED


def test_a_restart_of_the_api_loses_nothing(engine: Engine, tmp_path: Path) -> None:
    path = tmp_path / "jobs.sqlite3"
    store = JobStore(path)
    backend = engine.backend(store)
    slow = backend.submit("sleep", {"seconds": 2})
    queued = [backend.submit("echo", {"k": k}) for k in range(3)]
    wait_state(backend, slow.id, {RUNNING})
    backend.shutdown()  # the API goes away with jobs running and queued
    store.close()

    store = JobStore(path)  # a new API process on the same record
    again = engine.backend(store)
    for job in [slow, *queued]:
        done = wait_state(again, job.id, DONE)
        assert done.state == SUCCEEDED, done
    echoes = [again.get(j.id).result["echo"] for j in queued]  # type: ignore[union-attr]
    assert echoes == [{"k": k} for k in range(3)]


def test_a_job_recorded_but_never_handed_to_the_engine_runs_at_the_next_start(
    engine: Engine, store: JobStore
) -> None:
    # the API died between committing the row (the 202) and handing the job over
    orphan = store.create("echo", {"orphan": True})
    assert orphan.dispatched_at is None
    backend = engine.backend(store)
    done = wait_state(backend, orphan.id, DONE)
    assert done.state == SUCCEEDED and done.result is not None
    assert done.result["echo"] == {"orphan": True} and done.attempts == 1
