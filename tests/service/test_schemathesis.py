"""Property-based tests of the whole API from its own ``/openapi.json``, with every
check schemathesis has (``st run --checks all``): no server error; every response
conforms to its documented status, media type, headers and schema; a schema-valid
request is accepted (or answered with a documented domain problem,
``schemathesis_hooks.DOMAIN_PROBLEM_TYPES``), a schema-violating one refused; ``Allow``
on a 405 lists the documented methods; and, statefully, the OpenAPI links from
``POST /v1/refinements`` lead to the job's own operations.

Bounded: a few examples per operation, a few short stateful scenarios.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from hypothesis.stateful import run_state_machine_as_test
from schemathesis.checks import CHECKS
from schemathesis.config import SchemathesisConfig

from service.app import create_app
from service.settings import Settings
from tests.service import schemathesis_hooks

# The fuzzing of every operation (about 70 of them, 8 to 14 s each on 2 cores) was
# half the default suite's time once the route, re-plan and box fields came (13.4 min
# in all, measured 2026-12-22): it runs with the slow tests, which .ci/run runs too.
pytestmark = pytest.mark.slow

STATEFUL_SCENARIOS = 8
STATEFUL_STEPS = 6

EXAMPLES_PER_OPERATION = 12
EXAMPLES_PER_SOLVE = 3
EXAMPLES_PER_SURVEY = 2  # eight operations share the survey solve


# The schema is loaded when the module is collected (schemathesis parametrizes by
# operation then); the app's job store and solver process start in the fixture below.
_APP = create_app(
    Settings(
        db_path=Path(tempfile.mkdtemp(prefix="auvplan-schemathesis-")) / "jobs.sqlite3",
        workers=1,
        plan_workers=1,  # a solver process: a timed-out solve is stopped, not left running
        sync_time_limit_s=1.0,  # a generated survey of a huge area is a limit, not a stall
        job_time_limit_s=5.0,  # generated refinements must not hold the pool
        max_wait_s=0.2,  # nor ?wait= the test
        max_queued_jobs=20,
    )
)
# Explicit examples and random fuzzing; the coverage phase (every boundary of every
# field) is left out to keep the run bounded.  Solving operations get fewer examples.
_CONFIG = SchemathesisConfig.from_dict(
    {
        "seed": 5,
        "phases": {"coverage": {"enabled": False}},
        "generation": {"max-examples": EXAMPLES_PER_OPERATION},
        "operations": [
            {
                "include-path-regex": "^/v1/(missions|exports/surveys)",
                "generation": {"max-examples": EXAMPLES_PER_SURVEY},
            },
            {
                "include-path-regex": "^/v1/(plans|replans|missions|exports|refinements)",
                "generation": {"max-examples": EXAMPLES_PER_SOLVE},
            },
        ],
    }
)
schema = schemathesis.openapi.from_asgi("/openapi.json", _APP, config=_CONFIG)


@pytest.fixture(scope="module", autouse=True)
def running_app() -> Iterator[None]:
    with TestClient(_APP):  # runs the lifespan: job store and solver process
        yield


# Every registered check: the built-ins (with ST202 told the domain problem types) and
# any the hooks add.  Named here so that a check left out is a visible edit.
ALL_CHECKS = CHECKS.get_all()


def test_every_check_runs() -> None:
    names = set(CHECKS.get_all_names())
    for name in (
        "not_a_server_error",
        "status_code_conformance",
        "content_type_conformance",
        "response_schema_conformance",
        "response_headers_conformance",
        "positive_data_acceptance",
        "negative_data_rejection",
        "use_after_free",
        "ensure_resource_availability",
        "unsupported_method",
        "allow_header_conformance",
    ):
        assert name in names, name
    assert CHECKS.get_one("positive_data_acceptance") is (
        schemathesis_hooks.positive_data_acceptance
    )
    assert CHECKS.get_one("use_after_free") is schemathesis_hooks.use_after_free


def test_refinement_links_lead_to_the_job() -> None:
    """The 202 of ``POST /v1/refinements`` links its ``id`` to each job operation."""
    links = schema.raw_schema["paths"]["/v1/refinements"]["post"]["responses"]["202"]["links"]
    targets = {link["operationRef"] for link in links.values()}
    job_paths = [p for p in schema.raw_schema["paths"] if p.startswith("/v1/refinements/")]
    expected = {
        "#/paths/" + path.replace("~", "~0").replace("/", "~1") + "/" + method
        for path in job_paths
        for method in schema.raw_schema["paths"][path]
    }
    assert targets == expected
    assert all(link["parameters"] == {"job_id": "$response.body#/id"} for link in links.values())


@schema.parametrize()
@settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
def test_api_conforms_to_its_schema(case: schemathesis.Case) -> None:
    case.call_and_validate(checks=ALL_CHECKS)


def test_stateful_links() -> None:
    """Scenarios that follow the links: a job is created, read, exported, cancelled."""
    machine = schema.as_state_machine()
    run_state_machine_as_test(
        machine,
        settings=settings(
            max_examples=STATEFUL_SCENARIOS,
            stateful_step_count=STATEFUL_STEPS,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        ),
    )
