"""A CPU-time budget enforced by the kernel on a solver process.

FATROP has no time limit of its own, casadi's plugin calls no iteration callback,
and it ignores a failed function evaluation, so nothing inside the process can stop
a FATROP solve (docs/ocp.md, FATROP).  The job pool's solver processes are
disposable: the dispatcher replaces one that dies.  So there a FATROP solve runs
under ``RLIMIT_CPU``: once the process has used the solve's ``max_cpu_s`` more CPU
time (rounded up to whole seconds, the limit's unit), the kernel sends ``SIGXCPU``,
whose default action ends the process; the dispatcher reports the job as stopped at
its CPU-time limit (:data:`CPU_LIMIT_EXIT_CODE`).  Only for processes that may die:
never in the server's own process, nor in the CLI.
"""

from __future__ import annotations

import math
import resource
import signal
from collections.abc import Iterator
from contextlib import contextmanager

# multiprocessing's exit code of a process ended by SIGXCPU
CPU_LIMIT_EXIT_CODE = -int(signal.SIGXCPU)


def process_cpu_seconds() -> float:
    """User plus system CPU time this process has used (s)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


@contextmanager
def process_cpu_budget(seconds: float) -> Iterator[None]:
    """Within the block, the kernel ends this process once it has used ``seconds``
    more CPU time (whole seconds, rounded up); the previous limit is restored after.
    Core dumps are off meanwhile (``SIGXCPU`` would otherwise write one)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_CPU)
    core = resource.getrlimit(resource.RLIMIT_CORE)
    limit = math.ceil(process_cpu_seconds() + max(seconds, 0.0))
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_CORE, (0, core[1]))
    resource.setrlimit(resource.RLIMIT_CPU, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_CPU, (soft, hard))
        resource.setrlimit(resource.RLIMIT_CORE, core)
