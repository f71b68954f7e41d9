"""The first ``POST /v1/plans`` of a fresh service on an empty numba cache, with and
without the warm-up at start (``AUVPLAN_WARM_UP``): a real ``auvplan serve`` on a free
loopback port, each run with a cache directory of its own.  Prints, per run, the time
from the start to ``/readyz`` 200, then the first plan's and a second plan's latency
(another goal, so not served from the plan cache).

    .venv/bin/python deploy/first_plan.py            # both runs, about a minute
"""

from __future__ import annotations

import copy
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from service.schemas.plans import PlanRequest  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(warm_up: bool) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        port = free_port()
        env = {
            **os.environ,
            "PYTHONPATH": str(REPO),
            "NUMBA_CACHE_DIR": f"{tmp}/numba",
            "AUVPLAN_RHS_CACHE_DIR": f"{tmp}/rhs",
            "AUVPLAN_DB_PATH": f"{tmp}/jobs.sqlite3",
            "AUVPLAN_PORT": str(port),
            "AUVPLAN_WARM_UP": "true" if warm_up else "false",
            "AUVPLAN_LOG_LEVEL": "warning",
            # (the default 60 s limit of a plan was exceeded by a cold first plan on a
            # loaded machine: measure it whole)
            "AUVPLAN_SYNC_TIME_LIMIT_S": "600",
        }
        started = time.perf_counter()
        server = subprocess.Popen([sys.executable, "-m", "service.cli", "serve"], cwd=tmp, env=env)
        url = f"http://127.0.0.1:{port}"
        try:
            while True:
                try:
                    if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if server.poll() is not None:
                    raise RuntimeError("the server exited")
                time.sleep(0.05)
            ready_s = time.perf_counter() - started
            body = copy.deepcopy(PlanRequest.model_config["json_schema_extra"]["examples"][0])
            times = []
            for k in range(2):
                body["goal"]["position"][0] += 1.0 + k  # not the example: not cached
                t0 = time.perf_counter()
                r = httpx.post(f"{url}/v1/plans", json=body, timeout=120)
                times.append(time.perf_counter() - t0)
                assert r.status_code == 200, r.text
        finally:
            server.terminate()
            server.wait(timeout=30)
    return {"ready_s": ready_s, "first_plan_s": times[0], "second_plan_s": times[1]}


if __name__ == "__main__":
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    for warm in (False, True):
        out = run(warm)
        print(
            f"warm_up={str(warm).lower():5}  ready after {out['ready_s']:5.1f} s  "
            f"first plan {out['first_plan_s']:6.2f} s  second plan {out['second_plan_s']:5.2f} s"
        )
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
