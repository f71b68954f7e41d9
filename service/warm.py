"""Warm starts: what a process compiles once, done before it serves a request.

A plan's first solve in a fresh process pays for numba's compilation of the tracking
kernels (:mod:`tracking.kernels`, about 12 s on this machine's loaded cores when the
on-disk cache is empty; 0.4 s to load it when it is not) and for the lazy set-up of
the plan's own code path (about 2 s more: specialisations of the kernels for the
plan's arrays, first calls into the libraries).  The service does both at start,
before ``/readyz`` says ready (:func:`service.app.create_app`'s lifespan): each plan
process solves the example plan of the API's documentation once, each job process
loads the kernels, and no request pays for either.

The compiled right-hand side of the closed-loop verification
(:mod:`tracking.compiled_rhs`) is built per vehicle and actuator set, so it is not
warmed here: it needs a C compiler at run time (``gcc``; without one the verification
runs on casadi's virtual machine, the same numbers about half as fast) and keeps its
objects in ``AUVPLAN_RHS_CACHE_DIR``.
"""

from __future__ import annotations

import copy
import os
import time
from typing import Any

JSON = dict[str, Any]

# The names of the warm-up tasks in a solver process's registry ("module:function").
WARM_UP = "__warm_up__"
WARM_UP_TASK = "service.warm:warm_up_task"
WARM_UP_KERNELS_TASK = "service.warm:warm_up_kernels_task"

_done: JSON | None = None


def warm_up_kernels_task(request: JSON) -> JSON:
    """Compile the tracking kernels, or load them from numba's cache; the seconds taken."""
    from tracking.kernels import warm_up

    started = time.perf_counter()
    warm_up()
    return {"kernels_s": time.perf_counter() - started}


def warm_up_task(request: JSON) -> JSON:
    """The kernels, then the example plan of the API's documentation, solved once in
    this process (a second call in the same process returns at once)."""
    global _done
    if _done is not None:
        return {**_done, "again": True}
    from service.schemas.plans import PlanRequest
    from service.tasks import run_plan_task

    out = warm_up_kernels_task(request)
    example = copy.deepcopy(PlanRequest.model_json_schema()["examples"][0])
    started = time.perf_counter()
    run_plan_task(PlanRequest.model_validate(example).model_dump(mode="json"))
    _done = {**out, "plan_s": time.perf_counter() - started, "pid": os.getpid()}
    return dict(_done)
