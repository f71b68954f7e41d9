"""Solver processes: the loop that runs tasks by name, and a slot that owns one process.

A task is named ``"package.module:function"``; it takes the request as JSON and
returns the response as JSON, and raises an exception with ``field`` and ``reason``
(``DomainError``, ``ModelError``) for a request it cannot serve.  :func:`execute`
classifies what a task did into an outcome that crosses a process boundary as plain
data (those exceptions do not pickle faithfully): ``("ok", result)``,
``("domain", {detail, field, reason})`` or ``("error", {detail, field, traceback})``.
The embedded job backend, the synchronous solve pool and the Celery workers all run
tasks through it.
"""

from __future__ import annotations

import importlib
import multiprocessing
import threading
import traceback
from collections.abc import Callable, Mapping
from multiprocessing.connection import Connection
from typing import Any

JSON = dict[str, Any]
Outcome = tuple[str, Any]

SOLVER_PROCESS_NAME = "auvplan-solver"  # a process of this name may be killed and replaced

_disposable = False


def mark_disposable() -> None:
    """This process may be ended mid-task and replaced (an embedded solver process, a
    Celery pool process): a task may then bound itself from outside, e.g. a FATROP solve
    under ``RLIMIT_CPU`` (:mod:`service.cpu_budget`)."""
    global _disposable
    _disposable = True


def is_disposable() -> bool:
    return _disposable


def resolve_task(path: str) -> Callable[..., JSON]:
    """``"package.module:function"`` to the function."""
    module_name, _, name = path.partition(":")
    function: Callable[..., JSON] = getattr(importlib.import_module(module_name), name)
    return function


def execute(
    path: str,
    request: JSON,
    options: Mapping[str, Any] | None = None,
    *,
    passthrough: tuple[type[BaseException], ...] = (),
) -> Outcome:
    """Run task ``path`` on ``request`` and classify what happened (never raises, except
    the exception types in ``passthrough``, e.g. a worker's soft time limit)."""
    try:
        return "ok", resolve_task(path)(request, **(options or {}))
    except passthrough:
        raise
    except Exception as exc:  # noqa: BLE001 - every failure is reported to the caller
        field = getattr(exc, "field", None)
        reason = getattr(exc, "reason", None)
        if reason is not None:
            detail = f"{field}: {reason}" if field else str(reason)
            return "domain", {"detail": detail, "field": field, "reason": str(reason)}
        detail = f"{type(exc).__name__}: {exc}"[:2000]
        return "error", {"detail": detail, "field": None, "traceback": traceback.format_exc()}


def preload(tasks: Mapping[str, str]) -> None:
    """Import the tasks' modules (the solvers) before the first job arrives."""
    for path in tasks.values():
        try:
            resolve_task(path)
        except Exception:  # noqa: BLE001 - reported when a job of that kind runs
            pass


PROGRESS = "progress"  # the first item of a progress message, before the outcome


def _worker_main(conn: Connection, tasks: Mapping[str, str]) -> None:
    """Loop of a solver process: once its solvers are imported, send ``"ready"``; then
    receive ``(kind, request[, options[, progress]])``, send the outcome of
    :func:`execute`; ``None`` or a closed pipe ends it.  With ``progress`` true (a job
    engine that reads them) the task's :func:`service.progress.report_progress` calls
    are sent first, each as ``("progress", report)``."""
    from service.progress import progress_reporter

    mark_disposable()
    preload(tasks)
    conn.send("ready")
    while True:
        try:
            message = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if message is None:
            return
        kind, request, *rest = message
        options: JSON = rest[0] if rest else {}
        if len(rest) > 1 and rest[1]:
            with progress_reporter(lambda report: conn.send((PROGRESS, report))):
                conn.send(execute(tasks[kind], request, options))
        else:
            conn.send(execute(tasks[kind], request, options))


class Slot:
    """One solver process and the pipe to it; restarted after a kill."""

    def __init__(self, tasks: Mapping[str, str]) -> None:
        self._tasks = dict(tasks)
        self._ctx = multiprocessing.get_context("spawn")
        self.process: multiprocessing.process.BaseProcess | None = None
        self.conn: Connection | None = None
        self._ready = False
        # kill() runs from the thread serving a request (a time limit) and from the
        # shutdown: only one of them may close the pipe (a second os.close of the same
        # descriptor failed with EBADF, or could close a reused one)
        self._lock = threading.Lock()
        self.start()

    def start(self) -> None:
        parent, child = self._ctx.Pipe()
        self.process = self._ctx.Process(
            target=_worker_main, args=(child, self._tasks), daemon=True, name=SOLVER_PROCESS_NAME
        )
        self.process.start()
        child.close()
        self.conn = parent
        self._ready = False

    def wait_ready(self, timeout_s: float = 120.0) -> bool:
        """Block until the process has imported its solvers (a time limit counts from
        then, not from a spawn); False if it died or did not get there in time."""
        if self._ready:
            return True
        if self.conn is None:
            return False
        try:
            if self.conn.poll(timeout_s) and self.conn.recv() == "ready":
                self._ready = True
        except (EOFError, OSError):
            return False
        return self._ready

    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    def kill(self) -> None:
        with self._lock:
            process, conn = self.process, self.conn
            self.process, self.conn = None, None
        if process is not None and process.is_alive():
            process.kill()
        if process is not None:
            process.join(timeout=5)
        if conn is not None:
            conn.close()

    def restart(self) -> None:
        self.kill()
        self.start()

    def stop(self) -> None:
        if self.conn is not None and self.process is not None and self.process.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.process.join(timeout=2)
        self.kill()
