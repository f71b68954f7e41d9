"""How long a job whose whole worker vanished waits before it runs again (Celery backend).

Starts a real redis-server and two workers with the default lease
(``AUVPLAN_WORKER_LEASE_S``, 10 s), submits a job of 30 s of CPU, kills the worker
that runs it (its whole process group, main and pool processes: a machine that
disappeared) and times the moment the service's job record shows the job running
on the other worker.  Repeated ``--rounds`` times (the killed worker is started
again in between).  Requirement of issue 14: within 2 minutes (Redis's visibility
timeout alone would take twice the hard time limit, 620 s by default).  No asserts.

Run: ``.venv/bin/python bench/bench_jobs_failover.py [--rounds 3] [--lease 10]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.backends.celery_app import visibility_timeout_s  # noqa: E402
from service.backends.celery_backend import CeleryBackend  # noqa: E402
from service.jobs import RUNNING, JobStore  # noqa: E402
from service.settings import Settings  # noqa: E402
from tests.service.celery_cluster import Cluster, worker_of  # noqa: E402
from tests.service.job_tasks import TASKS  # noqa: E402

REQUIREMENT_S = 120.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--lease", type=float, default=Settings().worker_lease_s)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores, shared)")
    defaults = Settings()
    hard = defaults.job_time_limit_s + defaults.hard_time_limit_margin_s
    with tempfile.TemporaryDirectory() as tmp:
        env = {"AUVPLAN_WORKER_LEASE_S": f"{args.lease:g}"}
        cluster = Cluster(Path(tmp), size=2, env=env).start()
        backend = CeleryBackend(
            JobStore(Path(tmp) / "jobs.sqlite3"), TASKS, broker_url=cluster.url, lease_s=args.lease
        )
        backend.start()
        times = []
        try:
            for k in range(args.rounds):
                cluster.ensure()
                job = backend.submit("spin", {"seconds": 30})
                while (j := backend.get(job.id)) is not None and j.state != RUNNING:
                    time.sleep(0.01)
                first, _ = worker_of(j.worker if j else None)
                killed = time.monotonic()
                cluster.worker_named(first).kill()
                while (j := backend.get(job.id)) is not None and not (
                    j.state == RUNNING and j.attempts == 2
                ):
                    time.sleep(0.01)
                times.append(time.monotonic() - killed)
                second, _ = worker_of(j.worker if j else None)
                print(
                    f"round {k + 1}: {first} killed, running again on {second} "
                    f"after {times[-1]:.1f} s"
                )
                backend.cancel(job.id)
        finally:
            backend.shutdown()
            cluster.stop()
    print(
        f"time to re-run after a worker vanished: median {statistics.median(times):.1f} s, "
        f"max {max(times):.1f} s (lease {args.lease:g} s; requirement < {REQUIREMENT_S:g} s; "
        f"Redis's visibility timeout alone: {visibility_timeout_s(hard):g} s)"
    )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
