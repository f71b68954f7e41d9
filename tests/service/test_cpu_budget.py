"""The CPU-time budget that bounds FATROP in the service's solver processes
(``service.cpu_budget``): the kernel ends a process past it, the job pool reports a
time limit and replaces the process, and the library runs FATROP, and only FATROP,
inside the guard.  No timed assertions beyond generous upper bounds on waiting."""

from __future__ import annotations

import multiprocessing
import resource
import time
from contextlib import contextmanager
from typing import Any

import pytest

from ocp.driver import refine
from ocp.fatrop_guard import set_fatrop_guard
from ocp.options import RefineOptions
from service.cpu_budget import CPU_LIMIT_EXIT_CODE, process_cpu_budget, process_cpu_seconds
from service.jobs import FAILED, SUCCEEDED, JobStore
from tests.ocp.test_collocation import surge
from tests.service.test_jobs import manager_for, wait_until


def _spin_under_budget(budget_s: float, spin_s: float) -> None:
    with process_cpu_budget(budget_s):
        end = time.monotonic() + spin_s
        while time.monotonic() < end:
            pass


def test_the_kernel_ends_a_process_past_its_budget() -> None:
    child = multiprocessing.get_context("spawn").Process(target=_spin_under_budget, args=(1, 60))
    child.start()
    try:
        child.join(timeout=45)  # 1 to 2 s of CPU; the wait allows for a loaded machine
        assert child.exitcode == CPU_LIMIT_EXIT_CODE
    finally:
        if child.is_alive():
            child.kill()


def test_within_budget_the_previous_limits_are_restored() -> None:
    before = resource.getrlimit(resource.RLIMIT_CPU), resource.getrlimit(resource.RLIMIT_CORE)
    with process_cpu_budget(30.0):
        soft, _ = resource.getrlimit(resource.RLIMIT_CPU)
        assert process_cpu_seconds() < soft <= process_cpu_seconds() + 31
        assert resource.getrlimit(resource.RLIMIT_CORE)[0] == 0
    after = resource.getrlimit(resource.RLIMIT_CPU), resource.getrlimit(resource.RLIMIT_CORE)
    assert after == before


def test_a_job_past_its_cpu_budget_fails_with_a_time_limit_and_the_pool_goes_on(
    store: JobStore,
) -> None:
    manager = manager_for(store, time_limit_s=120.0)
    try:
        job = manager.submit("over_cpu_budget", {"budget_s": 1, "seconds": 60})
        assert wait_until(manager, job.id, timeout_s=60) == FAILED
        failed = manager.get(job.id)
        assert failed is not None and failed.error is not None
        assert failed.error["type"] == "/problems/time-limit"
        assert "max_cpu_s" in failed.error["detail"]
        after = manager.submit("echo", {})  # the slot's process was replaced
        assert wait_until(manager, after.id) == SUCCEEDED
    finally:
        manager.shutdown()


def test_the_library_runs_fatrop_and_only_fatrop_inside_the_guard() -> None:
    entered: list[float] = []

    @contextmanager
    def recording(seconds: float) -> Any:
        entered.append(seconds)
        yield

    problem = surge(bound=50.0)
    set_fatrop_guard(recording)
    try:
        ipopt = refine(problem, RefineOptions(intervals=12, max_cpu_s=7.0, verify=False))
        assert entered == []
        fatrop = refine(
            problem, RefineOptions(intervals=12, solver="fatrop", max_cpu_s=7.0, verify=False)
        )
        assert entered == [7.0]
    finally:
        set_fatrop_guard(None)
    assert ipopt.status == fatrop.status == "solved"
    assert any("bounded this FATROP solve from outside" in n for n in fatrop.notes)
    unguarded = refine(problem, RefineOptions(intervals=12, solver="fatrop", verify=False))
    assert any("does not bound a FATROP solve" in n for n in unguarded.notes)


@pytest.fixture
def store(tmp_path: Any) -> JobStore:
    return JobStore(tmp_path / "jobs.sqlite3")


@pytest.mark.slow
def test_a_fatrop_refinement_job_stops_at_max_cpu_s(tmp_path: Any) -> None:
    """End to end: a FATROP refinement whose solve needs about 10 s of CPU here (the
    turn between lanes 30 m apart in 60 s, N = 200, degree 5: 48 iterations; 4 s at
    degree 3) is stopped 1 to 2 s into its solve, the job fails with the time-limit
    problem, and the replaced solver process serves the next job."""
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings
    from tests.service.test_api_refinements import small_refinement, wait_for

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
    settings = Settings(db_path=tmp_path / "jobs.sqlite3", workers=1, plan_workers=0)
    with TestClient(create_app(settings)) as client:
        r = client.post("/v1/refinements", json=body)
        assert r.status_code == 202, r.text
        job = wait_for(client, r.headers["location"], timeout_s=240)
        assert job["state"] == "failed", job
        assert job["error"]["type"] == "/problems/time-limit", job["error"]
        assert "max_cpu_s" in job["error"]["detail"]
        assert job["result"] is None
        # the replaced solver process serves the next job
        r = client.post("/v1/refinements", json=small_refinement())
        assert wait_for(client, r.headers["location"])["state"] == "succeeded"
