"""The registry of kinds (service.registry): every reader sees the same kinds, and a
kind's task in a solver process answers what its use-case answers in-process."""

from __future__ import annotations

import argparse
import typing

from service import tasks
from service.cli import build_parser
from service.pool import SOLVES
from service.registry import KINDS
from service.schemas.decoupling import DecouplingRequest


def test_each_use_case_takes_its_request_and_returns_its_response() -> None:
    for kind in KINDS.values():
        hints = typing.get_type_hints(kind.function())
        first = next(iter(hints))  # the request parameter, whatever its name
        assert hints[first] is kind.request, kind.name
        assert hints["return"] is kind.response, kind.name


def test_the_pool_the_job_engines_and_the_cli_read_the_registry() -> None:
    sync = {k.name for k in KINDS.values() if k.mode == "sync" and not k.in_process}
    jobs = {k.name for k in KINDS.values() if k.mode == "job"}
    assert set(SOLVES) == sync and jobs == set(tasks.JOB_TASKS)
    assert sync and jobs and not sync & jobs
    for name, path in {**SOLVES, **tasks.JOB_TASKS}.items():
        module, _, function = path.partition(":")
        assert module == "service.tasks" and callable(getattr(tasks, function)), name
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert {k.cli for k in KINDS.values() if k.cli} <= set(commands)
    for kind in KINDS.values():
        if kind.judge is not None:
            assert kind.mode == "job" and callable(tasks.resolve(kind.judge)), kind.name


def test_an_unknown_task_name_is_no_attribute() -> None:
    assert not hasattr(tasks, "run_nothing_task")


def test_a_task_answers_what_its_use_case_answers() -> None:
    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "candidates": [[1, 0, 0, 0, 0, 0]],
    }
    through_task = tasks.run_decoupling_task(body)
    direct = KINDS["decoupling"].function()(DecouplingRequest.model_validate(body))
    through_task.pop("elapsed_s")
    expected = direct.model_dump(mode="json")
    expected.pop("elapsed_s")
    assert through_task == expected
    assert through_task["input_names"] == ["T1", "T5"]


def test_a_finished_job_is_judged_by_its_kinds_judge() -> None:
    unsolved = {"status": "iteration_limit", "solver_status": "Maximum_Iterations_Exceeded"}
    error = tasks.judge_result("refinement", unsolved)
    assert error is not None and error["type"] == "/problems/refinement-iteration-limit"
    assert tasks.judge_result("refinement", {"status": "solved"}) is None
    assert tasks.judge_result("decoupling", unsolved) is None  # a sync kind has no judge
    assert tasks.judge_result("no-such-kind", unsolved) is None


def test_each_registry_route_is_served_with_its_models() -> None:
    from service.app import create_app
    from service.settings import Settings

    paths = create_app(Settings()).openapi()["paths"]
    routed = [k for k in KINDS.values() if k.route is not None]
    assert routed  # the decoupling endpoint is one
    for kind in routed:
        assert kind.route is not None and kind.mode == "sync" and not kind.in_process
        operation = paths[kind.route.path]["post"]
        body = operation["requestBody"]["content"]["application/json"]["schema"]
        answer = operation["responses"]["200"]["content"]["application/json"]["schema"]
        assert body["$ref"].endswith(f"/{kind.request.__name__}")
        assert answer["$ref"].endswith(f"/{kind.response.__name__}")
        assert operation["summary"] == kind.route.summary
        assert operation["tags"] == list(kind.route.tags)
        assert "422" in operation["responses"]
