"""Structured logs with the request id, and settings from the environment."""

from __future__ import annotations

import io
import json
import logging

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.cli import build_parser
from service.observability import configure_logging
from service.settings import Settings, get_settings


@pytest.fixture
def log_stream() -> io.StringIO:
    stream = io.StringIO()
    names = ("service", "uvicorn", "uvicorn.error", "uvicorn.access")
    saved = {
        n: (
            logging.getLogger(n).handlers[:],
            logging.getLogger(n).level,
            logging.getLogger(n).propagate,
            logging.getLogger(n).disabled,
        )
        for n in names
    }
    configure_logging("info", json_lines=True, stream=stream)
    yield stream
    for n, (handlers, level, propagate, disabled) in saved.items():
        log = logging.getLogger(n)
        log.handlers, log.propagate, log.disabled = handlers, propagate, disabled
        log.setLevel(level)


def test_access_log_lines_are_json_with_the_request_id(
    settings: Settings, log_stream: io.StringIO
) -> None:
    with TestClient(create_app(settings)) as client:
        client.get("/v1/vehicles/remus100-paper", headers={"X-Request-ID": "trace-42"})
        client.get("/v1/vehicles/nope")
    lines = [json.loads(line) for line in log_stream.getvalue().splitlines() if line]
    access = [e for e in lines if e["logger"] == "service.access"]
    first = next(e for e in access if e.get("request_id") == "trace-42")
    assert first["status"] == 200 and first["route"] == "/v1/vehicles/{name}"
    assert first["method"] == "GET" and first["duration_ms"] >= 0
    missing = next(e for e in access if e["path"] == "/v1/vehicles/nope")
    assert missing["status"] == 404 and len(missing["request_id"]) == 32
    assert any(e["message"] == "service started" for e in lines)


def test_settings_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AUVPLAN_WORKERS", "3")
    monkeypatch.setenv("AUVPLAN_PORT", "9123")
    monkeypatch.setenv("AUVPLAN_DB_PATH", "/tmp/elsewhere.sqlite3")
    monkeypatch.setenv("AUVPLAN_MAX_BODY_BYTES", "4096")
    get_settings.cache_clear()
    try:
        s = get_settings()
        assert (s.workers, s.port, str(s.db_path), s.max_body_bytes) == (
            3,
            9123,
            "/tmp/elsewhere.sqlite3",
            4096,
        )
        assert get_settings() is s  # cached
    finally:
        get_settings.cache_clear()


def test_serve_command_line() -> None:
    args = build_parser().parse_args(
        [
            "serve",
            "--host",
            "0.0.0.0",
            "--port",
            "8080",
            "--db",
            "/data/j.sqlite3",
            "--workers",
            "4",
        ]
    )
    assert (args.host, args.port, str(args.db), args.workers) == (
        "0.0.0.0",
        8080,
        "/data/j.sqlite3",
        4,
    )
    defaults = build_parser().parse_args(["serve"])
    assert defaults.host is None and defaults.workers is None  # from the settings
