"""Fixtures: settings on a temporary job store, and an app served in-process."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    return Settings(
        db_path=tmp_path / "jobs.sqlite3",
        workers=1,
        plan_workers=0,  # plans in the test process's threads: no start-up per test
        warm_up=False,  # no warm-up per app (tests/service/test_warm_start.py tests it)
        job_time_limit_s=60.0,
        log_json=True,
    )


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings), raise_server_exceptions=False) as test_client:
        yield test_client
