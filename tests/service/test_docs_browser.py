"""``/docs`` and ``/redoc`` render in headless Chromium with the network closed.

Debian's ``chromium`` (installed by ``.ci/run``).  Where it is missing the tests skip,
with the reason, except under ``CI=true`` (``.ci/run`` sets it): there they fail, so CI
cannot pass without the offline-docs check.  Every host but the loopback is mapped to
NOTFOUND, so a page that needed a CDN would render nothing.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from tests.ci import in_ci
from tests.service.live import LiveServer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

MISSING = "Debian's chromium is not installed (.ci/run installs it: apt-get install chromium)"

pytestmark = [pytest.mark.browser]


@pytest.fixture(autouse=True)
def chromium_present() -> None:
    if CHROMIUM is None:
        if in_ci():  # a missing browser fails under CI
            pytest.fail(f"{MISSING}; CI=true, so the offline-docs check may not skip")
        pytest.skip(MISSING)


def render(url: str, profile: Path) -> str:
    assert CHROMIUM is not None
    result = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-quic",
            "--no-first-run",
            "--disable-extensions",
            f"--user-data-dir={profile}",
            "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
            "--virtual-time-budget=15000",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    with LiveServer(tmp_path_factory.mktemp("browser") / "jobs.sqlite3") as live:
        yield live


def test_swagger_ui_lists_the_operations_offline(server: LiveServer, tmp_path: Path) -> None:
    dom = render(f"{server.url}/docs", tmp_path / "profile")
    assert "swagger-ui" in dom
    assert "opblock" in dom, "Swagger UI did not render any operation"
    for path in ("/v1/vehicles", "/v1/decoupling", "/v1/connection", "/healthz"):
        assert path in dom, f"{path} missing from the rendered /docs"


def test_redoc_renders_offline(server: LiveServer, tmp_path: Path) -> None:
    dom = render(f"{server.url}/redoc", tmp_path / "profile")
    assert "/v1/decoupling" in dom
    assert "Decoupling vector fields" in dom
