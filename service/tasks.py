"""Solve functions run in the solver processes: request JSON in, response JSON out.

Each validates its request with the same schema as the HTTP layer (the request was
valid there: this is cheap), calls the library through the CLI's functions, and
returns ``model_dump(mode="json")``.  Domain errors propagate with their ``field``
and ``reason``; :mod:`service.pool` and the job engines carry them back.

:data:`JOB_TASKS` is the registry of job kinds: every engine (the embedded pool, a
Celery worker) runs a job by looking its kind up there, so a new kind of job is one
function and one entry.
"""

from __future__ import annotations

from typing import Any

JSON = dict[str, Any]

# Job kinds and the task each runs ("module:function", request JSON -> result JSON).
JOB_TASKS: dict[str, str] = {
    "refinement": "service.tasks:run_refinement_task",
    "refined_survey": "service.tasks:run_refined_survey_task",
}


def job_tasks(extra: str | None = None) -> dict[str, str]:
    """The registry, plus the kinds of ``extra`` (``"module:MAPPING"``, a mapping of
    kind to ``"module:function"``; ``AUVPLAN_EXTRA_JOB_TASKS``)."""
    from service.solver_processes import resolve_task

    registry = dict(JOB_TASKS)
    if extra:
        more: Any = resolve_task(extra)
        registry.update({str(k): str(v) for k, v in dict(more).items()})
    return registry


def run_plan_task(request: JSON, *, max_samples: int | None = None) -> JSON:
    from service.commands.plan import run_plan
    from service.schemas.plans import PlanRequest

    parsed = PlanRequest.model_validate(request)
    if max_samples is None:
        return run_plan(parsed).model_dump(mode="json")
    return run_plan(parsed, max_samples=max_samples).model_dump(mode="json")


def run_replan_task(request: JSON, *, max_samples: int | None = None) -> JSON:
    from service.commands.replan import run_replan
    from service.schemas.replans import ReplanRequest

    parsed = ReplanRequest.model_validate(request)
    if max_samples is None:
        return run_replan(parsed).model_dump(mode="json")
    return run_replan(parsed, max_samples=max_samples).model_dump(mode="json")


def run_survey_task(
    request: JSON,
    *,
    max_legs: int | None = None,
    export: JSON | None = None,
    refined: JSON | None = None,
) -> JSON:
    """The survey response, or with ``export`` (file name, origin, waypoint spacing) the
    survey as that mission file: ``{"text", "media_type"}``, with the refined turns of
    ``refined`` (a finished refined-survey job's result) in place of the kinematic ones."""
    from service.commands.survey import run_survey
    from service.schemas.survey import SurveyRequest

    if export is not None:
        from service.commands.export import render_survey_task

        return render_survey_task(request, export=export, max_legs=max_legs, refined=refined)
    return run_survey(SurveyRequest.model_validate(request), max_legs=max_legs).model_dump(
        mode="json"
    )


def run_decoupling_task(request: JSON) -> JSON:
    from service.adapter import run_decoupling
    from service.schemas.decoupling import DecouplingRequest

    return run_decoupling(DecouplingRequest.model_validate(request)).model_dump(mode="json")


def run_refinement_task(request: JSON) -> JSON:
    from ocp.fatrop_guard import set_fatrop_guard
    from service.commands.refine import run_refine
    from service.cpu_budget import process_cpu_budget
    from service.schemas.refinements import RefineRequest
    from service.solver_processes import is_disposable

    if is_disposable():
        # a disposable solver process (embedded, or a Celery pool process): FATROP, which
        # has no time limit, is bounded by the kernel (past max_cpu_s the process ends;
        # its job fails with the time-limit problem and the process is replaced)
        set_fatrop_guard(process_cpu_budget)
    return run_refine(RefineRequest.model_validate(request)).model_dump(mode="json")


def run_refined_survey_task(request: JSON) -> JSON:
    """A survey with every turn-around refined (``refine_turns``): the job of
    ``POST /v1/missions/survey`` with that option.  The survey's size was checked
    against ``max_survey_legs`` when the job was accepted."""
    from ocp.fatrop_guard import set_fatrop_guard
    from service.commands.survey import run_refined_survey
    from service.cpu_budget import process_cpu_budget
    from service.progress import report_progress
    from service.schemas.survey import SurveyRequest
    from service.solver_processes import is_disposable

    if is_disposable():
        set_fatrop_guard(process_cpu_budget)  # as for a refinement (FATROP has no time limit)

    def progress(done: int, total: int) -> None:
        report_progress(done=done, total=total, unit="turn-arounds")

    return run_refined_survey(SurveyRequest.model_validate(request), progress=progress).model_dump(
        mode="json"
    )


def refined_survey_error(result: JSON) -> JSON | None:
    """A refined survey none of whose turn-arounds was refined or kept (a robust
    kinematic turn over a refinement that is not) fails its job, keeping the result
    (each turn's reason is in its leg); one with some refined or kept succeeds, its
    ``refinement.status`` (``partial``), ``kept_legs`` and ``failed_legs`` saying which
    were not refined."""
    refinement = result.get("refinement") or {}
    if refinement.get("status") != "failed":
        return None
    reasons = [
        f"leg {leg['index']}: {leg['refinement']['reason']}"
        for leg in result.get("legs", [])
        if leg.get("refinement") and leg["refinement"].get("status") == "failed"
    ]
    return {
        "type": "/problems/survey-refinement-failed",
        "detail": "no turn-around of the survey was refined ("
        + "; ".join(reasons[:3])
        + ("; ..." if len(reasons) > 3 else "")
        + ")",
        "field": "body.refine_turns",
    }


def judge_result(kind: str, result: JSON) -> JSON | None:
    """The error a finished job of ``kind`` fails with although its task returned (the
    result kept), or ``None``: it succeeded."""
    if kind == "refinement":
        return refinement_error(result)
    if kind == "refined_survey":
        return refined_survey_error(result)
    return None


def refinement_error(result: JSON) -> JSON | None:
    """A refinement that ran but did not solve fails its job, keeping the result (the
    solver's last iterate, for diagnosis): infeasible, iteration or time limit."""
    status = str(result.get("status", "failed"))
    if status == "solved":
        return None
    titles = {
        "infeasible": "the refinement is infeasible under the limits given",
        "iteration_limit": "the solver reached its iteration limit before converging",
        "time_limit": "the solver reached its CPU-time limit before converging",
    }
    detail = f"{titles.get(status, 'the solver failed')} (solver status: "
    detail += f"{result.get('solver_status', '?')})"
    field = "body.refine" if status != "infeasible" else None
    # infeasible within the share of the bounds the plan may use: the margin is the
    # limit to change (ocp.driver's note says so)
    margin = [n for n in result.get("notes") or () if str(n).startswith("infeasible within")]
    if status == "infeasible" and margin:
        detail, field = f"{detail}: {margin[0]}", "body.refine.control_margin"
    return {
        "type": f"/problems/refinement-{status.replace('_', '-')}",
        "detail": detail,
        "field": field,
    }
