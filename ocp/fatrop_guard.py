"""The process-wide bound on FATROP solves.

FATROP has no time limit, casadi's plugin calls no iteration callback and ignores a
failed evaluation, so nothing inside the process can stop a FATROP solve.  A process
that may be ended can be bounded from outside: the service's solver processes install
``service.cpu_budget.process_cpu_budget`` here (a library hook, so that ``ocp`` does not
import the service).
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager

FatropGuard = Callable[[float], AbstractContextManager[None]]
_fatrop_guard: FatropGuard | None = None


def set_fatrop_guard(guard: FatropGuard | None) -> None:
    """Run every FATROP solver call of this process inside ``guard(max_cpu_s)``
    (``None``: unbounded, the default).  FATROP has no time limit, casadi's plugin calls
    no iteration callback and ignores a failed evaluation, so nothing in the process
    can stop it; a process that may be ended can be bounded from outside
    (``service.cpu_budget.process_cpu_budget``, the service's solver processes)."""
    global _fatrop_guard
    _fatrop_guard = guard


def fatrop_guard() -> FatropGuard | None:
    """The guard installed by :func:`set_fatrop_guard` (``None``: none)."""
    return _fatrop_guard


__all__ = ["FatropGuard", "fatrop_guard", "set_fatrop_guard"]
