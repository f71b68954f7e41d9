"""``compose.yaml`` against the Compose specification's JSON schema (the copy that the
``check-jsonschema`` package vendors: no network), and what the deployment needs of
it: the API, Redis and workers from one image, each with a health check, and one set
of job settings shared by the API and the workers, the API on the loopback unless told
otherwise."""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]


def compose_schema() -> dict[str, Any]:
    vendored = files("check_jsonschema.builtin_schemas.vendor") / "compose-spec.json"
    schema: dict[str, Any] = json.loads(vendored.read_text())
    return schema


def errors(document: Any) -> list[str]:
    validator = jsonschema.Draft202012Validator(compose_schema())
    return [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(document)]


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    document: dict[str, Any] = yaml.safe_load((REPO / "compose.yaml").read_text())
    return document


def test_compose_file_is_valid_against_the_compose_schema(compose: dict[str, Any]) -> None:
    assert errors(compose) == []
    # the check can fail: a misspelt key and a bad type are caught
    broken = json.loads(json.dumps(compose))
    broken["services"]["worker"]["helthcheck"] = broken["services"]["worker"].pop("healthcheck")
    broken["services"]["api"]["ports"] = "8000:8000"
    found = errors(broken)
    assert any("helthcheck" in e for e in found), found
    assert any("ports" in e for e in found), found


def test_api_redis_and_workers_from_one_image_with_health_checks(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert set(services) == {"api", "redis", "worker"}
    api, worker, redis = services["api"], services["worker"], services["redis"]
    # one image (docker build -t auvplan:local .), run by the API and the workers alike:
    # compose builds nothing, so it cannot make two tags of it
    assert "build" not in api and "build" not in worker
    assert api["image"] == worker["image"] == "${AUVPLAN_IMAGE:-auvplan:local}"
    assert api["pull_policy"] == worker["pull_policy"] == "never"
    assert (REPO / "Dockerfile").is_file()
    for name, service in services.items():
        assert service["healthcheck"]["test"][0] == "CMD", name
    assert worker["command"][:2] == ["auvplan", "worker"]
    assert worker["healthcheck"]["test"][1:] == ["auvplan", "worker", "--check"]
    assert worker["deploy"]["replicas"] >= 2
    assert api["command"] == ["auvplan", "serve"] and "/readyz" in api["healthcheck"]["test"][-1]
    for service in (api, worker):  # the same broker, backend and time limit
        env = service["environment"]
        assert env["AUVPLAN_JOBS_BACKEND"] == "celery"
        assert env["AUVPLAN_BROKER_URL"] == "redis://redis:6379/0"
        assert env["AUVPLAN_JOB_TIME_LIMIT_S"] == api["environment"]["AUVPLAN_JOB_TIME_LIMIT_S"]
        assert service["depends_on"]["redis"]["condition"] == "service_healthy"
    assert "--appendonly" in redis["command"]  # queued jobs survive a restart of Redis


def test_the_api_is_published_on_the_loopback_unless_told_otherwise(
    compose: dict[str, Any],
) -> None:
    api = compose["services"]["api"]
    (port,) = api["ports"]
    assert port == {
        "target": 8000,
        "host_ip": "${AUVPLAN_PUBLISH_HOST:-127.0.0.1}",
        "published": "${AUVPLAN_PUBLISH_PORT:-8000}",
    }
    # keys come from the environment of `docker compose` (none: the service runs open
    # and says so in its log)
    assert api["environment"]["AUVPLAN_API_KEYS"] == "${AUVPLAN_API_KEYS:-}"
    assert api["healthcheck"]["start_interval"] == "1s"
