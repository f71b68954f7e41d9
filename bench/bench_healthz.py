"""``/healthz`` latency while both cores solve refinements, against an idle server.

Starts the service on a loopback port with two solver processes, measures ``/healthz``
idle (the baseline), then with two long refinements running (and two queued), and
prints p50/p99 of both and their ratio.  Target (issue: the web service): p99 under
50 ms while both cores solve.  Run: ``.venv/bin/python bench/bench_healthz.py``.
"""

from __future__ import annotations

import copy
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.schemas.refinements import RefineRequest  # noqa: E402
from tests.service.live import LiveServer  # noqa: E402

TARGET_P99_S = 0.050


def long_refinement(k: int) -> dict[str, object]:
    body = copy.deepcopy(RefineRequest.model_config["json_schema_extra"]["examples"][0])
    body["refine"].update(intervals=120 + k, objective="time", horizon_s=[10.0, 80.0])
    return body


def latencies(url: str, count: int) -> list[float]:
    out = []
    with httpx.Client(timeout=5) as client:
        for _ in range(count):
            t0 = time.perf_counter()
            client.get(f"{url}/healthz").raise_for_status()
            out.append(time.perf_counter() - t0)
            time.sleep(0.005)
    return sorted(out)


def quantile(values: list[float], q: float) -> float:
    return values[int(q * (len(values) - 1))]


def main() -> None:
    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp) / "jobs.sqlite3", workers=2) as server,
    ):
        idle = latencies(server.url, 400)
        locations = []
        for k in range(4):
            r = httpx.post(f"{server.url}/v1/refinements", json=long_refinement(k), timeout=30)
            locations.append(server.url + r.headers["location"])
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if httpx.get(f"{server.url}/readyz", timeout=5).json()["jobs"]["running"] == 2:
                break
            time.sleep(0.05)
        busy = latencies(server.url, 400)
        running = httpx.get(f"{server.url}/readyz", timeout=5).json()["jobs"]["running"]
        for url in locations:
            httpx.delete(url, timeout=10)
    for name, values in (("idle", idle), ("both cores solving", busy)):
        print(
            f"/healthz {name:20s} p50 {1e3 * quantile(values, 0.5):7.2f} ms   "
            f"p99 {1e3 * quantile(values, 0.99):7.2f} ms"
        )
    p99 = quantile(busy, 0.99)
    print(
        f"p99 busy / idle {p99 / quantile(idle, 0.99):.2f}; solves running at the end: "
        f"{running}; target p99 < {1e3 * TARGET_P99_S:.0f} ms: "
        f"{'met' if p99 < TARGET_P99_S else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
