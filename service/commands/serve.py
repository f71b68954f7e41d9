"""``auvplan serve``: run the HTTP service with uvicorn.

Each option defaults to the settings (environment ``AUVPLAN_HOST``, ``AUVPLAN_PORT``,
``AUVPLAN_DB_PATH``, ``AUVPLAN_WORKERS``, ``AUVPLAN_JOBS_BACKEND``,
``AUVPLAN_BROKER_URL``, or a ``.env`` file).  One uvicorn process serves the API (the
job table must have a single owner).  Jobs run in ``--workers`` solver processes of
this machine (``--jobs-backend embedded``, the default), or on Celery workers that
reach the Redis at ``--broker-url`` (``--jobs-backend celery``; start them with
``auvplan worker``).  ``AUVPLAN_API_KEYS`` or ``AUVPLAN_API_KEYS_FILE`` make every
endpoint but the probes and the docs need a key, and give each key its own jobs
(:mod:`service.auth`); without them the service is open, and says so in its log.  The
solver processes are warmed before the port opens (:mod:`service.warm`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "serve", help="run the HTTP service", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--host", help="address to bind (default from settings: 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port (default from settings: 8000)")
    parser.add_argument("--db", type=Path, help="SQLite job store (default from settings)")
    parser.add_argument(
        "--workers", type=int, help="solver processes, embedded backend (default from settings: 2)"
    )
    parser.add_argument(
        "--jobs-backend",
        choices=("embedded", "celery"),
        help="engine of the jobs (default from settings: embedded)",
    )
    parser.add_argument("--broker-url", help="Redis URL of the Celery broker (celery backend)")
    parser.add_argument("--log-level", help="debug, info, warning, error")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from service.app import create_app
    from service.observability import configure_logging
    from service.settings import get_settings

    overrides: dict[str, Any] = {}
    for option, key in (
        ("host", "host"),
        ("port", "port"),
        ("db", "db_path"),
        ("workers", "workers"),
        ("jobs_backend", "jobs_backend"),
        ("broker_url", "broker_url"),
        ("log_level", "log_level"),
    ):
        value = getattr(args, option, None)
        if value is not None:
            overrides[key] = value
    base = get_settings()
    settings = type(base).model_validate({**base.model_dump(), **overrides}) if overrides else base
    configure_logging(settings.log_level, settings.log_json)
    if settings.jobs_backend == "celery" and not settings.broker_url:
        print(
            "auvplan serve: --jobs-backend celery needs --broker-url (or AUVPLAN_BROKER_URL)",
            file=sys.stderr,
        )
        return 2
    app = create_app(settings)
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_config=None,
        log_level=settings.log_level.lower(),
        access_log=False,
        timeout_graceful_shutdown=10,
    )
    return 0
