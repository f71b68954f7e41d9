"""What schemathesis must know of the contract that the OpenAPI document cannot say.

A well-formed request may still get a documented 422 that is an answer, not a refusal of
its form: a goal no motion reaches, a 6x6 metric that is not positive definite, input
fields that are not independent, a request over one of the service's configured limits.
Each has its own problem type.  ``positive_data_acceptance`` (ST202) is told those types
and nothing else: a ``/problems/validation-error`` (or any other 4xx) for a schema-valid
body still fails it.  ``use_after_free`` is told that a job's ``DELETE`` cancels it, leaving
it readable in state ``cancelled``.

Loaded by ``tests/service/test_schemathesis.py``, and by ``st run`` started from the
repository root (``schemathesis.toml`` names this file).
"""

from __future__ import annotations

import json
from typing import Any

import schemathesis
from schemathesis.checks import CHECKS
from schemathesis.specs.openapi import checks as openapi_checks

# The 422 problem types that answer a schema-valid request (service/errors.py,
# service/routers/plans.py); /problems/validation-error and /problems/solve-failed are
# not among them.
DOMAIN_PROBLEM_TYPES = frozenset(
    {
        "/problems/domain-error",
        "/problems/unreachable-goal",
        "/problems/unflyable-plan",
        "/problems/limit-exceeded",
    }
)

_builtin_positive_data_acceptance = openapi_checks.positive_data_acceptance
# The replacement below keeps the built-in's name, so that `--checks all` and the config's
# `[checks.positive_data_acceptance]` select it; schemathesis refuses a second check of
# one name, so the built-in is unregistered first (once: a hooks file may load twice).
if CHECKS.get_one("positive_data_acceptance") is _builtin_positive_data_acceptance:
    CHECKS.unregister("positive_data_acceptance")


def problem_type(response: Any) -> str | None:
    """The ``type`` of a problem+json body, else ``None``."""
    content_type = (response.headers.get("content-type") or [""])[0]
    if not content_type.startswith("application/problem+json"):
        return None
    try:
        body = json.loads(response.content)
    except ValueError:
        return None
    return body.get("type") if isinstance(body, dict) else None


def is_domain_answer(response: Any) -> bool:
    return response.status_code == 422 and problem_type(response) in DOMAIN_PROBLEM_TYPES


@schemathesis.check
def positive_data_acceptance(ctx: Any, response: Any, case: Any) -> bool | None:
    """The built-in ST202 check, except for a documented domain answer (same name: it
    takes the built-in's place, also under ``--checks all``)."""
    if is_domain_answer(response):
        return None
    result: bool | None = _builtin_positive_data_acceptance(ctx, response, case)
    return result


# A job's DELETE cancels it (docs/jobs.md, the operations' summaries): the job stays
# readable, in state "cancelled", with its error.  The built-in use-after-free check
# (deleted resources must answer 404) is told that and nothing else: any other read
# after a successful DELETE still fails it.
_builtin_use_after_free = openapi_checks.use_after_free
if CHECKS.get_one("use_after_free") is _builtin_use_after_free:
    CHECKS.unregister("use_after_free")


def is_cancelled_job(response: Any) -> bool:
    try:
        body = json.loads(response.content)
    except ValueError:
        return False
    return isinstance(body, dict) and body.get("state") == "cancelled" and "kind" in body


@schemathesis.check
def use_after_free(ctx: Any, response: Any, case: Any) -> bool | None:
    """The built-in check, except for reading a job that a DELETE cancelled."""
    if is_cancelled_job(response):
        return None
    result: bool | None = _builtin_use_after_free(ctx, response, case)
    return result
