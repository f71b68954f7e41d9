"""``auvplan serve``: run the HTTP service with uvicorn.

Each option defaults to the settings (environment ``AUVPLAN_HOST``, ``AUVPLAN_PORT``,
``AUVPLAN_DB_PATH``, ``AUVPLAN_WORKERS``, or a ``.env`` file).  One uvicorn process
serves the API; ``--workers`` sets the solver processes of the job pool, which is
what a refinement needs (the job store must have a single owner).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "serve", help="run the HTTP service", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--host", help="address to bind (default from settings: 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port (default from settings: 8000)")
    parser.add_argument("--db", type=Path, help="SQLite job store (default from settings)")
    parser.add_argument("--workers", type=int, help="solver processes (default from settings: 2)")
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
        ("log_level", "log_level"),
    ):
        value = getattr(args, option, None)
        if value is not None:
            overrides[key] = value
    base = get_settings()
    settings = type(base).model_validate({**base.model_dump(), **overrides}) if overrides else base
    configure_logging(settings.log_level, settings.log_json)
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
