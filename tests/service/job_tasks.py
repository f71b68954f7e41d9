"""Job tasks for the tests of the job store (run in the solver processes)."""

from __future__ import annotations

import os
import time
from typing import Any

from service.usecases.convert import DomainError


def echo(request: dict[str, Any]) -> dict[str, Any]:
    return {"status": "Solve_Succeeded", "echo": request, "pid": os.getpid()}


def sleep(request: dict[str, Any]) -> dict[str, Any]:
    time.sleep(float(request.get("seconds", 1.0)))
    return {"slept": request.get("seconds", 1.0)}


def domain_failure(request: dict[str, Any]) -> dict[str, Any]:
    raise DomainError("horizon_s", "the goal is not reachable in this horizon")


def raises(request: dict[str, Any]) -> dict[str, Any]:
    """A task that fails with an ordinary exception (a library bug)."""
    raise RuntimeError("the solver tripped over its own feet")


def crash(request: dict[str, Any]) -> dict[str, Any]:
    os._exit(3)


def spin(request: dict[str, Any]) -> dict[str, Any]:
    """Burn CPU for ``seconds`` (a stand-in for IPOPT in the latency test)."""
    end = time.monotonic() + float(request.get("seconds", 1.0))
    x = 0
    while time.monotonic() < end:
        x += 1
    return {"iterations": x}


def over_cpu_budget(request: dict[str, Any]) -> dict[str, Any]:
    """Spin past a CPU budget of ``budget_s`` (a stand-in for a FATROP solve that runs
    past max_cpu_s): the kernel ends the process."""
    from service.cpu_budget import process_cpu_budget

    with process_cpu_budget(float(request.get("budget_s", 1.0))):
        return spin({"seconds": request.get("seconds", 30.0)})


def stubborn(request: dict[str, Any]) -> dict[str, Any]:
    """Spin for ``seconds`` deaf to the signals a soft time limit or a polite stop send
    (a stand-in for a solver stuck in compiled code): only SIGKILL ends it."""
    import signal

    for sig in (signal.SIGUSR1, signal.SIGTERM, signal.SIGINT, signal.SIGALRM):
        signal.signal(sig, signal.SIG_IGN)
    return spin(request)


def progress_then_wait(request: dict[str, Any]) -> dict[str, Any]:
    """Report progress, then wait (at most 60 s) for the file ``request["release"]``."""
    from pathlib import Path

    from service.progress import report_progress

    report_progress(done=1, total=2, unit="steps")
    release = Path(request["release"])
    deadline = time.monotonic() + 60.0
    while not release.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    report_progress(done=2, total=2, unit="steps")
    return {"released": release.exists()}


TASKS = {
    name: f"tests.service.job_tasks:{name}"
    for name in (
        "echo",
        "sleep",
        "domain_failure",
        "raises",
        "crash",
        "spin",
        "over_cpu_budget",
        "stubborn",
        "progress_then_wait",
    )
}
