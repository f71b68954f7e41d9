"""The image, end to end, with a Docker engine (``make container-test``; CI has none).

Builds the image from the Dockerfile (the lock, two stages), starts a container with
an API key, waits for Docker to call it healthy, checks that it runs as uid 10001 and
that a request without the key is refused, posts a plan (twice: the first one's
latency against a second's) and a refinement job, restarts the container, and reads
the job back (still there, same result; the plan cache is gone, so a plan after the
restart is a cold process's first again).  Only the standard library: it runs with
any ``python3``.

    python3 deploy/container_test.py [--base-image TAG] [--keep]

``--base-image`` is passed as the build's ``BASE_IMAGE`` (``deploy/base-image.sh``
makes a stand-in where no registry is reachable).  Exit status 0 when every check
passed; the figures are printed (``docs/deployment.md`` keeps the last run's).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
IMAGE = "auvplan:container-test"
NAME = "auvplan-container-test"
VOLUME = "auvplan-container-test-data"
KEY = "container-test-key-5f1c"
UID = "10001"


def docker(*args: str, check: bool = True) -> str:
    out = subprocess.run(["docker", *args], capture_output=True, text=True, check=False)
    if check and out.returncode != 0:
        raise SystemExit(
            f"docker {' '.join(args)} failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
        )
    return out.stdout.strip()


def request(
    port: int, method: str, path: str, body: Any = None, key: str | None = KEY
) -> tuple[int, dict[str, str], Any, float]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method)
    if data is not None:
        req.add_header("Content-Type", "application/json")
    if key is not None:
        req.add_header("Authorization", f"Bearer {key}")
    started = time.perf_counter()
    try:
        with urllib.request.urlopen(req, timeout=300) as r:
            status, headers, raw = r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        status, headers, raw = e.code, dict(e.headers), e.read()
    elapsed = time.perf_counter() - started
    return status, headers, json.loads(raw) if raw else None, elapsed


def wait_healthy(timeout_s: float = 300.0) -> float:
    """Seconds until Docker's health check says healthy; also the lag behind /readyz."""
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        state = docker("inspect", "-f", "{{.State.Health.Status}}", NAME, check=False)
        if state == "healthy":
            return time.monotonic() - started
        if docker("inspect", "-f", "{{.State.Running}}", NAME, check=False) != "true":
            raise SystemExit("the container stopped:\n" + docker("logs", NAME, check=False))
        time.sleep(0.2)
    raise SystemExit("not healthy in time:\n" + docker("logs", "--tail", "50", NAME, check=False))


def wait_ready(port: int, timeout_s: float = 300.0) -> float:
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        try:
            if request(port, "GET", "/readyz", key=None)[0] == 200:
                return time.monotonic() - started
        except (urllib.error.URLError, ConnectionError, OSError):
            pass
        time.sleep(0.1)
    raise SystemExit("/readyz never answered 200")


def example(schema_module: str, name: str) -> Any:
    """The API documentation's example request, from the installed package."""
    code = (
        f"import json; from {schema_module} import {name}; "
        f"print(json.dumps({name}.model_json_schema()['examples'][0]))"
    )
    return json.loads(docker("exec", NAME, "python", "-c", code))


def check(condition: bool, what: str) -> None:
    print(("ok    " if condition else "FAIL  ") + what, flush=True)
    if not condition:
        raise SystemExit(1)


def build_image(base_image: str | None) -> None:
    """Build the image (on Docker before 25 from a copy of the Dockerfile without
    ``--start-interval``), print its size, and check that no source tree is in it."""
    build = ["build", "-t", IMAGE]
    if base_image:
        build += ["--build-arg", f"BASE_IMAGE={base_image}"]
    api = docker("version", "--format", "{{.Server.APIVersion}}")
    if tuple(int(part) for part in api.split(".")) < (1, 44):
        # Docker before 25 (API 1.44) rejects HEALTHCHECK --start-interval: build a copy
        # that probes every second throughout, which is what the start interval does
        # until the container is healthy (the lag measured below is the same)
        recipe = (REPO / "Dockerfile").read_text()
        assert "--interval=30s" in recipe and " --start-interval=1s" in recipe
        recipe = recipe.replace(" --start-interval=1s", "").replace(
            "--interval=30s", "--interval=1s"
        )
        variant = Path(tempfile.mkdtemp()) / "Dockerfile"
        variant.write_text(recipe)
        build += ["-f", str(variant)]
        print(f"Docker API {api} < 1.44: built without --start-interval, --interval=1s")
    started = time.monotonic()
    docker(*build, str(REPO))
    print(f"built {IMAGE} in {time.monotonic() - started:.0f} s", flush=True)
    size = int(docker("image", "inspect", "-f", "{{.Size}}", IMAGE))
    print(f"image size {size / 1e9:.2f} GB", flush=True)
    sources = docker("run", "--rm", IMAGE, "sh", "-c", "ls -d /app /src 2>/dev/null || true")
    check(sources == "", "no copy of the source tree in the image (/app, /src)")


def start_container(port: int) -> None:
    """A fresh container on a fresh volume, with the key, one worker of each kind."""
    docker("rm", "-f", NAME, check=False)
    docker("volume", "rm", VOLUME, check=False)
    docker(
        "run",
        "-d",
        "--name",
        NAME,
        "-p",
        f"127.0.0.1:{port}:8000",
        "-v",
        f"{VOLUME}:/data",
        "-e",
        f"AUVPLAN_API_KEYS={KEY}",
        "-e",
        "AUVPLAN_PLAN_WORKERS=1",
        "-e",
        "AUVPLAN_WORKERS=1",
        IMAGE,
    )


def check_started(port: int) -> None:
    """Ready, then healthy soon after; every process as uid 10001; no key, 401."""
    ready_s = wait_ready(port)
    lag_s = wait_healthy()  # counted from the first 200 of /readyz
    print(f"ready {ready_s:.1f} s after the start, healthy {lag_s:.1f} s later", flush=True)
    check(lag_s < 5.0, f"healthy {lag_s:.1f} s after ready")
    uid = docker("exec", NAME, "id", "-u")
    check(uid == UID, f"runs as uid {uid}")
    top = docker("top", NAME, "-o", "uid,pid,cmd")
    check(all(line.split()[0] == UID for line in top.splitlines()[1:]), "every process")
    status, headers, body, _ = request(port, "GET", "/v1/refinements", key=None)
    check(status == 401 and "Bearer" in headers.get("www-authenticate", ""), "no key: 401")


def plan_twice(port: int) -> Any:
    """Two plans (goals apart, so not from the plan cache), their latencies printed;
    the request, for a plan after the restart."""
    plan = example("service.schemas.plans", "PlanRequest")
    times = []
    for k in range(2):
        plan["goal"]["position"][0] += 1.0 + k  # not served from the plan cache
        status, _, body, elapsed = request(port, "POST", "/v1/plans", plan)
        check(status == 200, f"plan {k + 1}: {status}")
        times.append(elapsed)
    print(f"first plan {times[0]:.2f} s, second plan {times[1]:.2f} s", flush=True)
    return plan


def refinement_job(port: int) -> tuple[str | None, Any]:
    """A refinement job, followed until it ends: its URL and the finished job."""
    refine = example("service.schemas.refinements", "RefineRequest")
    status, headers, job, _ = request(port, "POST", "/v1/refinements?wait=60", refine)
    check(status == 202, f"refinement: {status}")
    url = headers.get("location") or headers.get("Location")
    deadline = time.monotonic() + 300
    while job["state"] in ("queued", "running") and time.monotonic() < deadline:
        job = request(port, "GET", f"{url}?wait=30")[2]
    check(job["state"] == "succeeded", f"refinement job {job['id']}: {job['state']}")
    return url, job


def check_restart(port: int, url: str | None, job: Any, plan: Any) -> None:
    """Restart the container: the job is still there with the same result, the uid the
    same, and a plan is a cold process's first again."""
    docker("restart", NAME)
    restarted = time.monotonic()
    ready_again = wait_ready(port)
    lag_again = wait_healthy()
    print(
        f"restarted: ready {ready_again:.1f} s after the restart, healthy {lag_again:.1f} s later",
        flush=True,
    )
    status, _, again, _ = request(port, "GET", str(url))
    check(status == 200 and again["state"] == "succeeded", "the job after a restart")
    check(again["result"] == job["result"], "its result unchanged")
    check(docker("exec", NAME, "id", "-u") == UID, "uid after the restart")
    status, _, _, after_s = request(port, "POST", "/v1/plans", plan)
    check(status == 200, "a plan after the restart")
    print(
        f"after the restart: first plan {after_s:.2f} s "
        f"({time.monotonic() - restarted:.0f} s after the restart)",
        flush=True,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base-image", help="BASE_IMAGE build argument")
    parser.add_argument("--port", type=int, default=18000)
    parser.add_argument("--keep", action="store_true", help="leave the container running")
    args = parser.parse_args()

    build_image(args.base_image)
    start_container(args.port)
    try:
        check_started(args.port)
        plan = plan_twice(args.port)
        url, job = refinement_job(args.port)
        check_restart(args.port, url, job, plan)
    finally:
        if not args.keep:
            docker("rm", "-f", NAME, check=False)
            docker("volume", "rm", VOLUME, check=False)
    print("container test passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
