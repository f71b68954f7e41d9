"""The one registry of kinds: what each kind of request is and who runs it.

A kind names its request and response models, its use-case function (``run(request)
-> response``, as ``"module:function"`` so that reading the registry imports no
solver), and how it is served:

- ``"sync"``: answered while the client waits, in a solver process of
  :class:`service.pool.SolvePool` (``in_process=True``: in the server's thread pool,
  for answers of milliseconds such as a trim); with a :class:`Route`, its ``POST``
  route is made from the entry (:mod:`service.routers.kinds`);
- ``"job"``: stored and run by the job engine (:mod:`service.backends`), its routes
  made by :func:`service.routers.job_routes.job_router`.

The solver pool (:data:`service.pool.SOLVES`), the job engines
(:data:`service.tasks.JOB_TASKS`, :func:`service.tasks.judge_result`) and the CLI
(:mod:`service.cli`) all read :data:`KINDS`; a new kind is one entry here and its
use-case module (``docs/architecture.md`` says how).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any, Literal

from pydantic import BaseModel

from service.schemas.decoupling import DecouplingRequest, DecouplingResponse
from service.schemas.plans import PlanRequest, PlanResponse
from service.schemas.refinements import RefineRequest, RefineResponse
from service.schemas.replans import ReplanRequest, ReplanResponse
from service.schemas.route import RouteRequest, RouteResponse
from service.schemas.survey import SurveyRequest, SurveyResponse
from service.schemas.trims import TrimRequest, TrimResponse

JSON = dict[str, Any]


class FileResponse(BaseModel):
    """An exported file as the solver process answers it (internal, never served as
    JSON): its text and media type."""

    text: str
    media_type: str


@dataclass(frozen=True)
class Route:
    """The HTTP route of a sync kind answered as it is (``POST path``, the request as
    body, the response as 200), made by :mod:`service.routers.kinds`: its path, the
    route's name (it makes the OpenAPI operation id), its summary, description and
    OpenAPI tags.  A kind whose answer a route must read (a plan's status: 422 when
    not planned) has its own router instead."""

    path: str
    name: str
    summary: str
    tags: tuple[str, ...]
    description: str | None = None


@dataclass(frozen=True)
class Kind:
    """One kind of request.

    Attributes
    ----------
    name : str
        The kind's name: the pool's solve name, the job's ``kind``, the metric label's
        prefix.
    request, response : type of pydantic model
        What :attr:`run` takes and returns.
    run : str
        ``"module:function"`` of the use-case, ``run(request, **options) -> response``.
    mode : {"sync", "job"}
        Answered at once, or a stored job.
    in_process : bool
        A sync kind answered in the server's thread pool, not in a solver process.
    judge : str or None
        ``"module:function"``, ``judge(result JSON) -> problem JSON or None``: the error
        a finished job fails with although its use-case returned (the result kept).
    cpu_guard : bool
        The use-case runs FATROP, which has no time limit of its own: in a disposable
        solver process the kernel bounds its CPU time (:mod:`service.cpu_budget`).
    progress : str or None
        The unit of the progress the use-case reports (``run(..., progress=f)`` with
        ``f(done, total)``), or None.
    cli : str or None
        The ``auvplan`` subcommand that reads a request from a file and prints the
        response (:mod:`service.cli`), and ``cli_help`` its help.
    route : Route or None
        A sync kind's own HTTP route, made from this entry (:mod:`service.routers.kinds`).
    """

    name: str
    request: type[BaseModel]
    response: type[BaseModel]
    run: str
    mode: Literal["sync", "job"] = "sync"
    in_process: bool = False
    judge: str | None = None
    cpu_guard: bool = False
    progress: str | None = None
    cli: str | None = None
    cli_help: str = ""
    route: Route | None = None

    @property
    def task(self) -> str:
        """The solver processes' task of this kind (request JSON -> response JSON):
        :func:`service.tasks.run_kind` by way of its ``run_<name>_task`` name."""
        return f"service.tasks:run_{self.name}_task"

    def function(self) -> Callable[..., BaseModel]:
        """The use-case function (importing its module: the solvers)."""
        function: Callable[..., BaseModel] = resolve(self.run)
        return function


@cache
def resolve(path: str) -> Callable[..., Any]:
    """``"package.module:function"`` to the function (importing its module once)."""
    module_name, _, name = path.partition(":")
    function: Callable[..., Any] = getattr(importlib.import_module(module_name), name)
    return function


KINDS: dict[str, Kind] = {
    kind.name: kind
    for kind in (
        Kind(
            "decoupling",
            DecouplingRequest,
            DecouplingResponse,
            "service.usecases.decoupling:run",
            cli="decoupling",
            cli_help="decoupling vector fields, candidate checks and kinematic controllability",
            route=Route(
                "/v1/decoupling",
                "decoupling",
                "Decoupling vector fields of an actuator set, and kinematic controllability",
                tags=("analysis",),
            ),
        ),
        Kind(
            "plan",
            PlanRequest,
            PlanResponse,
            "service.usecases.plan:run",
            cli="plan",
            cli_help="concatenated kinematic motions from a start to a goal, with controls "
            "and a simulation check",
        ),
        Kind(
            "survey",
            SurveyRequest,
            SurveyResponse,
            "service.usecases.survey:run",
            cli="survey",
            cli_help="lawnmower survey: transects and turn-arounds from kinematic motions",
        ),
        Kind(
            "survey_export",
            SurveyRequest,
            FileResponse,
            "service.usecases.exports:run_survey_file",
        ),
        Kind(
            "route",
            RouteRequest,
            RouteResponse,
            "service.usecases.route:run",
            cli="route",
            cli_help="a route through waypoints: each leg planned (trims and maneuvers, or "
            "kinematic motions) and flown in closed loop",
        ),
        Kind("route_export", RouteRequest, FileResponse, "service.usecases.route:run_file"),
        Kind(
            "refinement",
            RefineRequest,
            RefineResponse,
            "service.usecases.refinement:run",
            mode="job",
            judge="service.usecases.refinement:job_error",
            cpu_guard=True,
            cli="refine",
            cli_help="direct-collocation refinement on the full forced dynamics with "
            "actuator limits",
        ),
        Kind(
            "refined_survey",
            SurveyRequest,
            SurveyResponse,
            "service.usecases.survey:run_refined",
            mode="job",
            judge="service.usecases.survey:job_error",
            cpu_guard=True,
            progress="turn-arounds",
        ),
        Kind("trim", TrimRequest, TrimResponse, "service.usecases.trims:run", in_process=True),
        Kind(
            "replan",
            ReplanRequest,
            ReplanResponse,
            "service.usecases.replan:run",
            cli="replan",
            cli_help="a plan from a moving start with the actuator set as it now is (a fin "
            "jammed or lost): the plan, or what remains and the alternatives",
        ),
    )
}


def kind_of_task(task_name: str) -> Kind | None:
    """The kind whose :attr:`Kind.task` function is named ``task_name``."""
    for kind in KINDS.values():
        if kind.task.endswith(f":{task_name}"):
            return kind
    return None


def solver_kinds() -> dict[str, str]:
    """The sync kinds a solver process serves, by name: their tasks."""
    return {k.name: k.task for k in KINDS.values() if k.mode == "sync" and not k.in_process}


def job_kinds() -> dict[str, str]:
    """The job kinds, by name: their tasks (the job engines' registry)."""
    return {k.name: k.task for k in KINDS.values() if k.mode == "job"}
