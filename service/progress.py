"""Progress of a running job, reported by its task from inside the solver process.

A task calls :func:`report_progress` (``done``, ``total``, ``unit``, any JSON) as it
goes; the engine that runs it has installed a reporter that carries the report to the
API's job record (the embedded engine: a message on the solver process's pipe; Celery:
the job's ``STARTED`` entry in the result backend, which the API's monitor reads).
Outside a job (the CLI, a synchronous solve) no reporter is installed and a report is
dropped.  A report never fails the task: a lost one only leaves the record behind.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

logger = logging.getLogger("service.progress")

JSON = dict[str, Any]

_reporter: Callable[[JSON], None] | None = None


@contextmanager
def progress_reporter(reporter: Callable[[JSON], None]) -> Iterator[None]:
    """Install ``reporter`` for the task run inside the block (one task at a time runs in
    a solver process)."""
    global _reporter
    previous, _reporter = _reporter, reporter
    try:
        yield
    finally:
        _reporter = previous


def report_progress(**progress: Any) -> None:
    """Tell the job's record how far the task has got (JSON values)."""
    if _reporter is None:
        return
    try:
        _reporter(dict(progress))
    except Exception:  # noqa: BLE001 - progress is information, never the job's failure
        logger.warning("a progress report was lost", exc_info=True)
