"""The Celery backend's faults, with a real redis-server and two real workers (``slow``):
jobs sent through the HTTP API finish on the workers; a pool process killed mid-solve,
or a whole worker killed, leads to a re-run that succeeds; the hard time limit ends a
solve deaf to signals; a restart of the API loses nothing."""

from __future__ import annotations

import copy
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.backends.celery_backend import CeleryBackend
from service.jobs import FAILED, RUNNING, SUCCEEDED, Job, JobBackend, JobStore
from service.schemas.refinements import RefineRequest
from service.tasks import JOB_TASKS
from tests.service.celery_cluster import Cluster, needs_redis, pid_alive, worker_of
from tests.service.job_tasks import TASKS
from tests.service.live import LiveServer

pytestmark = [pytest.mark.slow, needs_redis]

DONE = {SUCCEEDED, FAILED, "cancelled"}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    cluster = Cluster(tmp_path_factory.mktemp("celery-faults")).start()
    try:
        yield cluster
    finally:
        cluster.stop()


@pytest.fixture
def backend(cluster: Cluster, tmp_path: Path) -> Iterator[CeleryBackend]:
    cluster.ensure()
    backend = CeleryBackend(
        JobStore(tmp_path / "jobs.sqlite3"),
        {**JOB_TASKS, **TASKS},
        broker_url=cluster.url,
        lease_s=3.0,
        hard_margin_s=2.0,
    )
    backend.start()
    try:
        yield backend
    finally:
        for job in backend.store.unfinished():
            backend.cancel(job.id)
        backend.shutdown()
        cluster.ensure()


def wait_job(backend: JobBackend, job_id: str, test: Any, timeout_s: float = 90) -> Job:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = backend.get(job_id)
        assert job is not None
        if test(job):
            return job
        time.sleep(0.02)
    raise AssertionError(f"job {job_id}: condition not met in {timeout_s} s: {backend.get(job_id)}")


def refinement(intervals: int = 10) -> dict[str, Any]:
    body = copy.deepcopy(RefineRequest.model_config["json_schema_extra"]["examples"][0])
    body["refine"]["intervals"] = intervals
    return RefineRequest.model_validate(body).model_dump(mode="json")


def celery_server(db: Path, cluster: Cluster) -> LiveServer:
    env = {
        "AUVPLAN_JOBS_BACKEND": "celery",
        "AUVPLAN_BROKER_URL": cluster.url,
        "AUVPLAN_PLAN_WORKERS": "0",
    }
    return LiveServer(db, env=env)


def test_jobs_sent_through_the_http_api_finish_on_the_workers(
    cluster: Cluster, tmp_path: Path
) -> None:
    cluster.ensure()
    db = tmp_path / "jobs.sqlite3"
    with celery_server(db, cluster) as server:
        ready = httpx.get(f"{server.url}/readyz", timeout=10).json()
        assert ready["jobs_backend"] == "celery" and ready["solver_processes"] == 2
        locations = []
        for _ in range(4):
            r = httpx.post(f"{server.url}/v1/refinements", json=refinement(), timeout=30)
            assert r.status_code == 202, r.text
            locations.append(r.headers["location"])
        jobs = []
        for location in locations:
            deadline = time.monotonic() + 120
            while (job := httpx.get(server.url + location, params={"wait": 5}, timeout=15).json())[
                "state"
            ] in ("queued", "running"):
                assert time.monotonic() < deadline
            assert job["state"] == "succeeded", job
            assert job["result"]["status"] == "solved"
            jobs.append(job)
    # the service's record names the worker that ran each job: one of the two
    store = JobStore(db)
    ran_on = {worker_of(store.get(j["id"]).worker)[0] for j in jobs}  # type: ignore[union-attr]
    assert ran_on <= {w.name for w in cluster.workers}, ran_on
    assert all(j["attempts"] == 1 for j in jobs)


def test_sigkill_of_the_pool_process_mid_solve_runs_the_job_again(
    backend: CeleryBackend,
) -> None:
    job = backend.submit("refinement", refinement(intervals=120))  # seconds of IPOPT
    running = wait_job(backend, job.id, lambda j: j.state == RUNNING)
    nodename, pid = worker_of(running.worker)
    os.kill(pid, signal.SIGKILL)  # the pool process, mid-solve; its worker lives on
    done = wait_job(backend, job.id, lambda j: j.state in DONE, timeout_s=180)
    assert done.state == SUCCEEDED, done
    assert done.attempts == 2  # the killed run, then the one that answered
    assert done.result is not None and done.result["status"] == "solved"
    assert worker_of(done.worker)[1] != pid


def test_killing_a_whole_worker_runs_its_job_on_the_other(
    backend: CeleryBackend, cluster: Cluster
) -> None:
    job = backend.submit("spin", {"seconds": 8})  # a long solve, on one process
    running = wait_job(backend, job.id, lambda j: j.state == RUNNING and j.attempts == 1)
    first, _ = worker_of(running.worker)
    killed_at = time.monotonic()
    cluster.worker_named(first).kill()  # main and pool processes: a machine gone
    # the requirement: run again within 2 minutes
    again = wait_job(backend, job.id, lambda j: j.attempts == 2 and j.state == RUNNING, 120)
    rerun_s = time.monotonic() - killed_at
    second, _ = worker_of(again.worker)
    assert second != first
    print(f"\nre-run on {second} {rerun_s:.1f} s after {first} was killed (lease 3 s)")
    done = wait_job(backend, job.id, lambda j: j.state in DONE, timeout_s=120)
    assert done.state == SUCCEEDED and done.attempts == 2, done
    assert worker_of(done.worker)[0] == second
    assert [r[:2] for r in backend.redispatched] == [(job.id, first)]


def test_the_hard_time_limit_ends_a_solve_that_ignores_signals(
    cluster: Cluster, tmp_path: Path
) -> None:
    cluster.ensure()
    backend = CeleryBackend(
        JobStore(tmp_path / "jobs.sqlite3"),
        TASKS,
        broker_url=cluster.url,
        time_limit_s=1.0,
        hard_margin_s=2.0,
    )
    backend.start()
    try:
        job = backend.submit("stubborn", {"seconds": 60})
        running = wait_job(backend, job.id, lambda j: j.state == RUNNING)
        _, pid = worker_of(running.worker)
        failed = wait_job(backend, job.id, lambda j: j.state in DONE, timeout_s=45)
        assert failed.state == FAILED and failed.error is not None
        assert failed.error["type"] == "/problems/time-limit"
        deadline = time.monotonic() + 20
        while pid_alive(pid):  # killed (SIGKILL): the soft limit's signal was ignored
            assert time.monotonic() < deadline
            time.sleep(0.05)
        after = backend.submit("echo", {})
        assert wait_job(backend, after.id, lambda j: j.state in DONE).state == SUCCEEDED
    finally:
        backend.shutdown()


def test_a_restart_of_the_api_process_loses_nothing(cluster: Cluster, tmp_path: Path) -> None:
    cluster.ensure()
    db = tmp_path / "jobs.sqlite3"
    server = celery_server(db, cluster).start()
    try:
        locations = []
        for _ in range(6):
            r = httpx.post(f"{server.url}/v1/refinements", json=refinement(), timeout=30)
            assert r.status_code == 202, r.text
            locations.append(r.headers["location"])
    finally:
        server.stop(kill=True)  # the API dies at once, with jobs queued and running

    with celery_server(db, cluster) as again:
        for location in locations:
            deadline = time.monotonic() + 180
            while (job := httpx.get(again.url + location, params={"wait": 5}, timeout=15).json())[
                "state"
            ] in ("queued", "running"):
                assert time.monotonic() < deadline
            assert job["state"] == "succeeded", job
            assert job["result"]["status"] == "solved"
        listed = httpx.get(f"{again.url}/v1/refinements", timeout=10).json()
        assert {j["id"] for j in listed} >= {loc.rsplit("/", 1)[1] for loc in locations}


def test_the_worker_command_and_its_health_check(cluster: Cluster) -> None:
    import subprocess
    import sys

    from tests.service.live import REPO

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        env.pop("AUVPLAN_BROKER_URL", None)
        return subprocess.run(
            [sys.executable, "-m", "service.cli", *args],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )

    cluster.ensure()
    assert cli("worker", "--check", "--broker-url", cluster.url).returncode == 0
    empty = cluster.url.rsplit("/", 1)[0] + "/1"  # a Redis database no worker uses
    missing = cli("worker", "--check", "--broker-url", empty)
    assert missing.returncode == 1 and "no live worker" in missing.stderr
    for args in (("worker",), ("serve", "--jobs-backend", "celery")):
        refused = cli(*args)
        assert refused.returncode == 2 and "broker-url" in refused.stderr, refused.stderr


def test_a_job_delivered_twice_returns_one_result(backend: CeleryBackend, cluster: Cluster) -> None:
    from service.backends.celery_app import runs_key

    job = backend.submit("echo", {"once": True})
    done = wait_job(backend, job.id, lambda j: j.state in DONE)
    assert done.state == SUCCEEDED and done.result is not None
    client = cluster.redis.client()
    assert int(client.get(runs_key(job.id)) or 0) == 1
    backend._send(done)  # the same job's message again (a re-send, a redelivery)
    deadline = time.monotonic() + 30

    def in_flight() -> bool:  # queued, or held unacknowledged by a worker
        held = [*client.lrange("auvplan-jobs", 0, -1), *client.hvals("unacked")]
        return any(job.id.encode() in message for message in held)

    while in_flight():  # until a worker has consumed and acknowledged it
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.5)  # (the moment between a worker's pop and its note of the message)
    assert not in_flight()
    assert int(client.get(runs_key(job.id)) or 0) == 1  # it did not run again
    meta = backend.app.backend.get_task_meta(job.id, cache=False)  # type: ignore[union-attr]
    assert meta["status"] == "SUCCESS" and meta["result"]["payload"] == done.result
    again = backend.get(job.id)
    assert again is not None and again.result == done.result and again.attempts == 1


def test_a_fatrop_refinement_past_max_cpu_s_fails_with_a_time_limit_not_a_rerun(
    backend: CeleryBackend,
) -> None:
    """The embedded engine's CPU-time bound on FATROP holds on the workers too: the
    kernel ends the pool process (SIGXCPU) 1 to 2 s into a solve that needs about
    10 s here, and the job fails with the time-limit problem, run once."""
    from tests.service.test_api_refinements import small_refinement

    body = small_refinement()
    body["goal"] = {"position": [0.0, 30.0, 10.0], "euler_deg": [0, 0, 180]}
    body["refine"].update(
        intervals=200,
        degree=5,
        horizon_s=60.0,
        solver="fatrop",
        max_cpu_s=1.0,
        max_iterations=1000,
    )
    request = RefineRequest.model_validate(body).model_dump(mode="json")
    job = backend.submit("refinement", request)
    failed = wait_job(backend, job.id, lambda j: j.state in DONE, timeout_s=240)
    assert failed.state == FAILED and failed.error is not None, failed
    assert failed.error["type"] == "/problems/time-limit", failed.error
    assert "max_cpu_s" in failed.error["detail"]
    assert failed.attempts == 1 and failed.result is None
    after = backend.submit("echo", {})  # the worker replaced its pool process
    assert wait_job(backend, after.id, lambda j: j.state in DONE).state == SUCCEEDED


def test_a_refined_survey_runs_on_the_celery_workers(cluster: Cluster, tmp_path: Path) -> None:
    """The refined-survey kind through the HTTP API on the Celery engine: the same job,
    the same result as on the embedded engine (tests/service/test_refined_survey.py)."""
    from tests.service.test_refined_survey import survey_body

    cluster.ensure()
    # the uncertainty box at the nominal model, as the embedded engine's job has it
    # (tests/service/test_refined_survey.py, finished_job: with the default box the
    # turns' warm starts are the plans of the largest margins, in reverse, and one
    # refinement ends 0.03 m off); this test checks the job on the Celery engine
    body = survey_body()
    body["tracking"]["uncertainty"] = {"drag_scale": [1.0, 1.0], "inertia_scale": [1.0, 1.0]}
    with celery_server(tmp_path / "jobs.sqlite3", cluster) as server:
        r = httpx.post(f"{server.url}/v1/missions/survey", json=body, timeout=60)
        assert r.status_code == 202, r.text
        deadline = time.monotonic() + 240
        url = server.url + r.headers["location"]
        while (job := httpx.get(url, params={"wait": 5}, timeout=15).json())["state"] in (
            "queued",
            "running",
        ):
            assert time.monotonic() < deadline
        assert job["state"] == "succeeded", job["error"]
        assert job["kind"] == "refined_survey"
        summary = job["result"]["refinement"]
        assert summary["status"] == "refined" and summary["solves"] == 2
        assert summary["refined_legs"] == [1, 3, 5]
        for leg in job["result"]["legs"][1::2]:
            nominal = leg["verification"]["closed_loop"]["cases"][0]
            assert nominal["final_position_error_m"] < 3e-3  # measured 3e-5 and 2.5e-4 m
