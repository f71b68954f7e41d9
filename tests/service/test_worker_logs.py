"""A Celery worker's log with ``AUVPLAN_LOG_JSON=true`` (``slow``): every line is a JSON
object (no banner, Celery's own records included), with a real redis-server and a real
``auvplan worker``."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from service.backends.celery_backend import CeleryBackend
from service.jobs import SUCCEEDED, JobStore
from tests.service.celery_cluster import Cluster, needs_redis
from tests.service.job_tasks import TASKS
from tests.service.test_jobs_celery import DONE, wait_job

pytestmark = [pytest.mark.slow, needs_redis]


def test_a_worker_logs_json_lines_when_asked(tmp_path: Path) -> None:
    cluster = Cluster(tmp_path / "cluster", size=1, env={"AUVPLAN_LOG_JSON": "true"}).start()
    backend = CeleryBackend(JobStore(tmp_path / "jobs.sqlite3"), TASKS, broker_url=cluster.url)
    backend.start()
    try:
        job = backend.submit("echo", {"n": 1})
        assert wait_job(backend, job.id, lambda j: j.state in DONE).state == SUCCEEDED
        time.sleep(0.5)  # (the worker's line about the task it finished)
    finally:
        backend.shutdown()
        cluster.stop()
    # Celery prints one line itself at a warm shutdown (``safe_say`` from its signal
    # handler, where logging could deadlock): the one line that is not JSON
    shutdown = "worker: Warm shutdown (MainProcess)"
    text = cluster.workers[0].log_path.read_text()
    assert text.count(shutdown) == 1
    lines = [line for line in text.splitlines() if line and line != shutdown]
    records = [json.loads(line) for line in lines]  # each line a JSON object, or this fails
    assert all({"time", "level", "logger", "message"} <= set(r) for r in records)
    loggers = {r["logger"] for r in records}
    assert "service.worker" in loggers and any(name.startswith("celery") for name in loggers)
    ready = [r for r in records if r["message"] == "worker ready"]
    assert len(ready) == 1 and len(ready[0]["start"]) == 16
    assert any(job.id in r["message"] for r in records)  # Celery's lines about the task
