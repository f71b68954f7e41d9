"""``auvplan worker``: a Celery worker that runs the service's jobs.

It takes jobs from the Redis broker that ``auvplan serve --jobs-backend celery``
sends them to, runs each kind's task (:data:`service.tasks.JOB_TASKS`) in one of
``--concurrency`` pool processes, and keeps a heartbeat in Redis so that the API
notices when it is gone.  Start as many as you like, on any machine that reaches
the Redis and has the same version installed.  Options default to the settings
(``AUVPLAN_BROKER_URL``, ``AUVPLAN_WORKERS``, ``AUVPLAN_JOB_TIME_LIMIT_S``, ...): give a
worker the same job time limit as the API.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "worker", help="run a Celery worker for the jobs", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--broker-url", help="Redis URL of the broker (default from settings)")
    parser.add_argument(
        "--concurrency", type=int, help="pool processes (default from settings: workers, 2)"
    )
    parser.add_argument("--name", help="node name, unique per worker (default auvplan-PID@HOST)")
    parser.add_argument("--log-level", help="debug, info, warning, error")
    parser.add_argument(
        "--check",
        action="store_true",
        help="health check: exit 0 if a worker of this host has a live heartbeat in Redis",
    )
    parser.set_defaults(handler=run)


def check(broker_url: str, result_url: str | None) -> int:
    """0 if a worker on this host (``...@HOSTNAME``) has a live heartbeat, else 1."""
    import socket

    from service.backends.celery_app import redis_client, worker_key

    try:
        found = next(
            iter(
                redis_client(result_url or broker_url).scan_iter(
                    match=worker_key(f"*@{socket.gethostname()}"), count=1000
                )
            ),
            None,
        )
    except Exception as exc:  # noqa: BLE001 - any failure is an unhealthy worker
        print(f"auvplan worker --check: {exc}", file=sys.stderr)
        return 1
    if found is None:
        print("auvplan worker --check: no live worker on this host", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    import logging

    from celery.signals import setup_logging

    from service.backends.celery_app import make_celery
    from service.backends.celery_worker import default_nodename, install_worker_hooks
    from service.observability import WORKER_LOGGERS, configure_logging
    from service.settings import get_settings
    from service.tasks import job_tasks
    from service.warm import warm_up_kernels_task

    settings = get_settings()
    broker_url = args.broker_url or settings.broker_url
    if not broker_url:
        print("auvplan worker: --broker-url (or AUVPLAN_BROKER_URL) is needed", file=sys.stderr)
        return 2
    if args.check:
        return check(broker_url, settings.result_url)
    concurrency = args.concurrency or settings.workers
    if concurrency < 1:
        print("auvplan worker: --concurrency must be at least 1", file=sys.stderr)
        return 2
    app = make_celery(
        broker_url,
        result_url=settings.result_url,
        job_tasks=job_tasks(settings.extra_job_tasks),
        time_limit_s=settings.job_time_limit_s,
        hard_margin_s=settings.hard_time_limit_margin_s,
    )
    install_worker_hooks(app, lease_s=settings.worker_lease_s, concurrency=concurrency)
    level = (args.log_level or settings.log_level).upper()

    # Celery configures no logging when a receiver of setup_logging exists: the worker
    # logs as the API does (JSON lines with AUVPLAN_LOG_JSON, the default), Celery's
    # and kombu's records included; the pool processes inherit the handler (fork).
    @setup_logging.connect(weak=False)
    def _logging(**_: Any) -> None:
        configure_logging(level, settings.log_json, names=WORKER_LOGGERS)

    configure_logging(level, settings.log_json, names=WORKER_LOGGERS)
    logging.captureWarnings(True)  # Celery's warnings too (as records of py.warnings)
    # the kernels compiled (or loaded from numba's cache) in the main process, before
    # the pool forks: every pool process starts with them (service/warm.py)
    if settings.warm_up:
        warmed = warm_up_kernels_task({})
        logging.getLogger("service.worker").info(
            "kernels warmed", extra={"seconds": round(warmed["kernels_s"], 3)}
        )
    argv = [
        "worker",
        f"--concurrency={concurrency}",
        f"--hostname={args.name or default_nodename()}",
        f"--loglevel={level}",
        "--pool=prefork",
        "--without-gossip",  # no worker events are used; heartbeats are in Redis
    ]
    if settings.log_json:  # (an option of celery's command, before the sub-command)
        argv.insert(0, "--quiet")  # no banner: every line of the log is a JSON object
    app.worker_main(argv=argv)
    return 0
