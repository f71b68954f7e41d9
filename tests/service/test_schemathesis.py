"""Property-based tests of the whole API from its own ``/openapi.json``: no server
error, and every response conforms to its documented status, media type and schema.

Bounded: a few examples per operation (the whole run takes well under a minute).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.config import SchemathesisConfig
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from service.app import create_app
from service.settings import Settings

EXAMPLES_PER_OPERATION = 12
EXAMPLES_PER_SOLVE = 5


# The schema is loaded when the module is collected (schemathesis parametrizes by
# operation then); the app's job store and solver process start in the fixture below.
_APP = create_app(
    Settings(
        db_path=Path(tempfile.mkdtemp(prefix="auvplan-schemathesis-")) / "jobs.sqlite3",
        workers=1,
        plan_workers=0,
        sync_time_limit_s=2.0,  # a generated survey of a huge area is a limit, not a stall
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
                "include-path-regex": "^/v1/(plans|missions|exports|refinements)",
                "generation": {"max-examples": EXAMPLES_PER_SOLVE},
            }
        ],
    }
)
schema = schemathesis.openapi.from_asgi("/openapi.json", _APP, config=_CONFIG)


@pytest.fixture(scope="module", autouse=True)
def running_app() -> Iterator[None]:
    with TestClient(_APP):  # runs the lifespan: job store and solver process
        yield


@schema.parametrize()
@settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
def test_api_conforms_to_its_schema(case: schemathesis.Case) -> None:
    case.call_and_validate(
        checks=[
            not_a_server_error,
            status_code_conformance,
            content_type_conformance,
            response_schema_conformance,
        ]
    )
