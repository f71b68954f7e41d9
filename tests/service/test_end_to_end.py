"""End to end: ``auvplan serve`` on a loopback port, a plan and a refinement job, a
restart, and the finished job read back; a crash while a job runs, and the job run
again by the next server."""

from __future__ import annotations

import copy
import os
import signal
import time
from pathlib import Path
from typing import Any

import httpx

from service.schemas.plans import PlanRequest
from service.schemas.refinements import RefineRequest
from tests.service.live import LiveServer


def example(model: Any) -> dict[str, Any]:
    return copy.deepcopy(model.model_config["json_schema_extra"]["examples"][0])


def wait_state(
    url: str, states: set[str], timeout_s: float = 90.0, block_s: float = 2.0
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = httpx.get(url, params={"wait": block_s}, timeout=10).json()
        if job["state"] in states:
            return job
        time.sleep(0.05)
    raise AssertionError(f"{url} never reached {states}")


def test_plan_refine_restart_and_read_back(tmp_path: Path) -> None:
    db = tmp_path / "jobs.sqlite3"
    server = LiveServer(db, workers=1, env={"AUVPLAN_PLAN_WORKERS": "1"}).start()
    try:
        plan = httpx.post(f"{server.url}/v1/plans", json=example(PlanRequest), timeout=60)
        assert plan.status_code == 200, plan.text
        assert plan.json()["status"] == "planned"
        assert plan.headers["x-request-id"]

        body = example(RefineRequest)
        body["refine"].update(intervals=12)
        created = httpx.post(f"{server.url}/v1/refinements", json=body, timeout=30)
        assert created.status_code == 202
        url = server.url + created.headers["location"]
        done = wait_state(url, {"succeeded", "failed"})
        assert done["state"] == "succeeded", done
    finally:
        server.stop()

    # a new server process on the same store reads the finished job back
    with LiveServer(db, workers=1) as again:
        job = httpx.get(again.url + created.headers["location"], timeout=10).json()
        assert job["state"] == "succeeded"
        assert job["result"] == done["result"]
        assert httpx.get(f"{again.url}/healthz", timeout=5).json() == {"status": "ok"}


def child_processes(pid: int) -> list[int]:
    """The processes ``pid`` started (Linux: /proc/PID/task/TID/children)."""
    children: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        children += [int(c) for c in (task / "children").read_text().split()]
    return children


def test_a_job_running_when_the_server_dies_is_run_again(tmp_path: Path) -> None:
    db = tmp_path / "jobs.sqlite3"
    server = LiveServer(db, workers=1).start()
    body = example(RefineRequest)
    body["refine"]["intervals"] = 80
    try:
        # a first, small job: once it has run, the solver process has imported its
        # solvers and takes the next job at once
        warm = copy.deepcopy(body)
        warm["refine"].update(intervals=12)  # as in the test above: it succeeds
        first = httpx.post(f"{server.url}/v1/refinements", json=warm, timeout=30)
        done = wait_state(server.url + first.headers["location"], {"succeeded", "failed"})
        assert done["state"] == "succeeded", done
        # then the solver processes are frozen (SIGSTOP): the next job is handed over and
        # recorded running, and cannot end before the crash, however fast the machine
        assert server.process is not None
        for child in child_processes(server.process.pid):
            os.kill(child, signal.SIGSTOP)
        created = httpx.post(f"{server.url}/v1/refinements", json=body, timeout=30)
        assert created.status_code == 202
        location = created.headers["location"]
        running = wait_state(server.url + location, {"running"}, 60, block_s=0)
        assert running["state"] == "running"
    finally:
        server.stop(kill=True)  # the server and its (stopped) solvers die mid-solve

    with LiveServer(db, workers=1) as again:
        job = wait_state(again.url + location, {"succeeded", "failed"}, timeout_s=120)
        assert job["state"] == "succeeded", job
        assert job["attempts"] == 2  # run again after the crash
        ready = httpx.get(f"{again.url}/readyz", timeout=5).json()
        assert ready["jobs"]["succeeded"] == 2  # the small job and this one
