"""The job store and the solver pool, without HTTP."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from service.backends.embedded import EmbeddedBackend
from service.jobs import (
    CANCELLED,
    FAILED,
    QUEUED,
    RUNNING,
    SUCCEEDED,
    Job,
    JobBackend,
    JobStore,
)
from tests.service.job_tasks import TASKS


def wait_until(manager: JobBackend, job_id: str, timeout_s: float = 30.0) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = manager.get(job_id)
        assert job is not None
        if job.finished:
            return job.state
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} did not finish")


@pytest.fixture
def store(tmp_path: Path) -> JobStore:
    return JobStore(tmp_path / "jobs.sqlite3")


def manager_for(store: JobStore, **kwargs: object) -> EmbeddedBackend:
    manager = EmbeddedBackend(store, TASKS, workers=1, **kwargs)  # type: ignore[arg-type]
    manager.start()
    return manager


def test_store_round_trip_and_conditional_finish(store: JobStore) -> None:
    job = store.create("echo", {"a": [1, 2.5]})
    assert job.state == QUEUED and job.request == {"a": [1, 2.5]}
    assert store.mark_running(job.id)
    assert not store.mark_running(job.id)  # only from queued
    assert store.finish(job.id, SUCCEEDED, result={"x": 1})
    assert not store.finish(job.id, FAILED, error={"detail": "late"})  # first end wins
    again = store.get(job.id)
    assert again is not None and again.state == SUCCEEDED and again.result == {"x": 1}
    assert again.attempts == 1 and again.finished_at is not None
    assert store.counts()[SUCCEEDED] == 1
    assert store.get("missing") is None


def test_jobs_run_in_another_process_and_succeed(store: JobStore) -> None:
    import os

    manager = manager_for(store)
    try:
        job = manager.submit("echo", {"n": 3})
        assert wait_until(manager, job.id) == SUCCEEDED
        done = manager.get(job.id)
        assert done is not None and done.result is not None
        assert done.result["echo"] == {"n": 3}
        assert done.result["pid"] != os.getpid()
    finally:
        manager.shutdown()


def test_domain_errors_and_crashes_fail_the_job_with_the_reason(store: JobStore) -> None:
    manager = manager_for(store)
    try:
        bad = manager.submit("domain_failure", {})
        assert wait_until(manager, bad.id) == FAILED
        job = manager.get(bad.id)
        assert job is not None and job.error is not None
        assert job.error["field"] == "body.horizon_s" and "not reachable" in job.error["detail"]
        assert job.error["type"] == "/problems/domain-error"

        crashed = manager.submit("crash", {})
        assert wait_until(manager, crashed.id) == FAILED
        job = manager.get(crashed.id)
        assert job is not None and job.error is not None
        assert "died" in job.error["detail"]

        # the slot's process was replaced: the next job runs
        after = manager.submit("echo", {})
        assert wait_until(manager, after.id) == SUCCEEDED
    finally:
        manager.shutdown()


def echo_pid(manager: JobBackend) -> int:
    job = manager.submit("echo", {})
    assert wait_until(manager, job.id) == SUCCEEDED
    done = manager.get(job.id)
    assert done is not None and done.result is not None
    return int(done.result["pid"])


def test_time_limit_kills_the_solve(store: JobStore) -> None:
    manager = manager_for(store, time_limit_s=0.5)
    try:
        before = echo_pid(manager)
        # an hour's sleep: it ends within wait_until's 30 s only if the limit kills it
        job = manager.submit("sleep", {"seconds": 3600})
        assert wait_until(manager, job.id) == FAILED
        failed = manager.get(job.id)
        assert failed is not None and failed.error is not None
        assert "time limit" in failed.error["detail"]
        assert echo_pid(manager) != before  # the process that slept was replaced
    finally:
        manager.shutdown()


def test_the_manager_survives_a_judge_an_observer_and_a_run_that_raise(
    store: JobStore,
) -> None:
    observed: list[str] = []

    def judge(kind: str, result: dict[str, object]) -> dict[str, object] | None:
        if "echo" in result and result["echo"] == {"judge": "raise"}:
            raise ValueError("the judge broke")
        return None

    def observer(job: Job, seconds: float) -> None:
        observed.append(job.id)
        if job.request == {"observer": "raise"}:
            raise ValueError("the metrics broke")

    manager = manager_for(store, judge=judge, on_finished=observer)
    try:
        judged = manager.submit("echo", {"judge": "raise"})
        assert wait_until(manager, judged.id) == SUCCEEDED  # a result is never lost
        done = manager.get(judged.id)
        assert done is not None and done.result is not None
        assert done.result["echo"] == {"judge": "raise"}

        watched = manager.submit("echo", {"observer": "raise"})
        assert wait_until(manager, watched.id) == SUCCEEDED

        broken = manager.submit("raises", {})
        assert wait_until(manager, broken.id) == FAILED
        failed = manager.get(broken.id)
        assert failed is not None and failed.error is not None
        assert "RuntimeError" in failed.error["detail"]
        assert "traceback" not in failed.error  # logged, not handed to the client

        after = manager.submit("echo", {"n": 1})  # and the manager still runs jobs
        assert wait_until(manager, after.id) == SUCCEEDED
        # the end is recorded before the observer hears of it (a waiter polling the
        # store can see it first): give the observer its moment, with a bound
        deadline = time.monotonic() + 10.0
        while len(observed) < 4 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert observed == [judged.id, watched.id, broken.id, after.id]
    finally:
        manager.shutdown()


def test_cancel_running_and_queued_jobs(store: JobStore) -> None:
    manager = manager_for(store)
    try:
        running = manager.submit("sleep", {"seconds": 30})
        queued = manager.submit("echo", {})
        deadline = time.monotonic() + 20
        while (job := manager.get(running.id)) is not None and job.state != RUNNING:
            assert time.monotonic() < deadline
            time.sleep(0.02)
        cancelled = manager.cancel(queued.id)
        assert cancelled is not None and cancelled.state == CANCELLED
        cancelled = manager.cancel(running.id)
        assert cancelled is not None and cancelled.state == CANCELLED
        # the killed process is replaced and takes new work
        after = manager.submit("echo", {})
        assert wait_until(manager, after.id) == SUCCEEDED
        final = manager.get(queued.id)
        assert final is not None and final.state == CANCELLED  # never ran
        assert final.attempts == 0
    finally:
        manager.shutdown()


def test_wait_returns_when_the_job_finishes(store: JobStore) -> None:
    manager = manager_for(store)
    try:
        job = manager.submit("sleep", {"seconds": 0.3})

        async def main() -> tuple[str, str]:
            early = await manager.wait(job.id, 0.01)
            late = await manager.wait(job.id, 30)
            assert early is not None and late is not None
            return early.state, late.state

        early, late = asyncio.run(main())
        assert early in (QUEUED, RUNNING) and late == SUCCEEDED
    finally:
        manager.shutdown()


def test_restart_reruns_or_fails_interrupted_jobs(tmp_path: Path) -> None:
    path = tmp_path / "jobs.sqlite3"
    store = JobStore(path)
    queued = store.create("echo", {"k": "queued"})
    interrupted = store.create("echo", {"k": "interrupted"})
    store.mark_running(interrupted.id)
    exhausted = store.create("echo", {"k": "exhausted"})
    store.mark_running(exhausted.id)
    store.requeue(exhausted.id)
    store.mark_running(exhausted.id)  # second attempt, also interrupted
    store.close()

    store = JobStore(path)  # "the server restarts"
    manager = manager_for(store, max_attempts=2)
    try:
        assert wait_until(manager, queued.id) == SUCCEEDED
        assert wait_until(manager, interrupted.id) == SUCCEEDED
        job = manager.get(exhausted.id)
        assert job is not None and job.state == FAILED and job.error is not None
        assert "interrupted by a restart" in job.error["detail"]
    finally:
        manager.shutdown()


def test_restart_marks_running_jobs_failed_when_told_not_to_rerun(tmp_path: Path) -> None:
    store = JobStore(tmp_path / "jobs.sqlite3")
    job = store.create("echo", {})
    store.mark_running(job.id)
    manager = manager_for(store, rerun_interrupted=False)
    try:
        failed = manager.get(job.id)
        assert failed is not None and failed.state == FAILED
    finally:
        manager.shutdown()


def test_synchronous_solves_in_processes_with_a_time_limit_that_kills() -> None:
    from service.errors import DomainFailure, LimitExceeded
    from service.pool import SolveFailed, SolvePool

    async def main() -> None:
        pool = SolvePool(1, solves=TASKS)
        pool.start()
        try:
            first = await pool.run("echo", {"n": 1}, timeout_s=30)
            assert first["echo"] == {"n": 1}
            with pytest.raises(LimitExceeded):  # an hour's sleep, stopped at 0.5 s
                await pool.run("sleep", {"seconds": 3600}, timeout_s=0.5)
            # the stuck process was replaced (another pid) and the next solve runs
            second = await pool.run("echo", {"n": 2}, timeout_s=30)
            assert second["echo"] == {"n": 2} and second["pid"] != first["pid"]
            with pytest.raises(DomainFailure) as failure:
                await pool.run("domain_failure", {}, timeout_s=30)
            assert failure.value.field == "horizon_s"
            with pytest.raises(SolveFailed):
                await pool.run("crash", {}, timeout_s=30)
            assert pool.alive() == 1
        finally:
            pool.shutdown()

    asyncio.run(main())


def test_old_finished_jobs_are_deleted_at_start(store: JobStore) -> None:
    old = store.create("echo", {})
    store.finish(old.id, SUCCEEDED, result={})
    recent = store.create("echo", {})
    store.finish(recent.id, SUCCEEDED, result={})
    waiting = store.create("echo", {"k": 1})
    with store._cursor() as cur:  # ended 40 days ago
        cur.execute(
            "UPDATE jobs SET finished_at = ? WHERE id = ?", (time.time() - 40 * 86400, old.id)
        )
    manager = manager_for(store, retention_s=30 * 86400)
    try:
        assert store.get(old.id) is None
        assert store.get(recent.id) is not None
        assert wait_until(manager, waiting.id) == SUCCEEDED  # unfinished jobs are kept
    finally:
        manager.shutdown()
