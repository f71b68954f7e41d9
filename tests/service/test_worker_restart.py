"""A worker killed mid-job and restarted under the same name (``slow``): what Docker does
to a worker container whose main process dies (the same hostname, pid 1 again, so the
same Celery name).  Real redis-server, real ``auvplan worker`` processes.

Before start ids, the restarted worker renewed the very heartbeat key of its previous
start, the API never noticed the loss, and the job waited for Redis's visibility
timeout (11.5 minutes with the default limits; 10.7 minutes with these).  The lease
here (20 s) is longer than the restart takes, so the name's heartbeat never lapses:
only the start id can tell the API that the job's holder is gone.
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from service.backends.celery_app import runs_key, visibility_timeout_s, worker_key
from service.backends.celery_backend import CeleryBackend
from service.jobs import RUNNING, SUCCEEDED, JobStore
from service.tasks import JOB_TASKS
from tests.service.celery_cluster import Cluster, needs_redis, worker_of
from tests.service.job_tasks import TASKS
from tests.service.test_jobs_celery import DONE, wait_job

pytestmark = [pytest.mark.slow, needs_redis]

LEASE_S = 20.0


@pytest.fixture
def one_worker(tmp_path: Path) -> Iterator[Cluster]:
    cluster = Cluster(tmp_path / "cluster", size=1, env={"AUVPLAN_WORKER_LEASE_S": f"{LEASE_S:g}"})
    cluster.start()
    try:
        yield cluster
    finally:
        cluster.stop()


def test_a_worker_restarted_under_its_name_gets_its_lost_job_again_within_the_lease(
    one_worker: Cluster, tmp_path: Path
) -> None:
    backend = CeleryBackend(
        JobStore(tmp_path / "jobs.sqlite3"),
        {**JOB_TASKS, **TASKS},
        broker_url=one_worker.url,
        lease_s=LEASE_S,
        hard_margin_s=2.0,
    )
    backend.start()
    try:
        worker = one_worker.workers[0]
        assert worker.name == f"w1@{socket.gethostname()}"
        job = backend.submit("spin", {"seconds": 3})
        running = wait_job(backend, job.id, lambda j: j.state == RUNNING and j.attempts == 1)
        name, first_pid = worker_of(running.worker)
        assert name == worker.name
        redis = one_worker.redis.client()
        first_beat = redis.get(worker_key(worker.name))
        assert first_beat is not None

        worker.kill()  # SIGKILL of its process group mid-job: main and pool processes
        killed_at = time.monotonic()
        worker.start()  # the same name again, as a restarted container has
        # (start() returns once the name has a heartbeat: here the old start's, still
        # alive; the new start's beat replaces it once its main process is ready)
        first_start = json.loads(first_beat)["start"]
        while json.loads(redis.get(worker_key(worker.name)) or b"{}").get("start") == first_start:
            assert time.monotonic() - killed_at < LEASE_S, "the new start never beat"
            time.sleep(0.05)
        restarted_s = time.monotonic() - killed_at
        # the name's heartbeat never lapsed (the lease outlasts the restart): the old
        # rule (re-send when the heartbeat lapses) cannot have re-sent the job
        assert restarted_s < LEASE_S, f"the restart took {restarted_s:.1f} s"
        second_beat = redis.get(worker_key(worker.name))
        assert second_beat is not None and second_beat != first_beat

        done = wait_job(backend, job.id, lambda j: j.state in DONE, timeout_s=LEASE_S + 5 + 60)
        finished_s = time.monotonic() - killed_at
        print(
            f"\nrestart {restarted_s:.1f} s, job finished {finished_s:.1f} s after the kill "
            f"(lease {LEASE_S:g} s; visibility timeout {visibility_timeout_s(302):.0f} s)"
        )
        assert finished_s < LEASE_S + 5, f"finished {finished_s:.1f} s after the kill"
        # what happened, in the job's record: two runs, the second on the new start
        assert done.state == SUCCEEDED and done.attempts == 2, done
        new_name, new_pid = worker_of(done.worker)
        assert new_name == worker.name and new_pid != first_pid
        assert done.result is not None and done.result["iterations"] > 0
        assert [(r[0], r[1], r[3]) for r in backend.redispatched] == [
            (job.id, worker.name, "restarted")
        ]
        # once: two runs were started (the killed one and the one that answered)
        assert int(redis.get(runs_key(job.id)) or 0) == 2
    finally:
        backend.shutdown()
