"""Benchmark of the job engines: 40 refinements to the embedded backend (2 solver
processes) and to Celery (2 workers of 1 process each, a real redis-server), against
direct calls of the refinement in this process.

Prints, for each engine: jobs per second, and the overhead per job, the time a
solver slot spends on a job beyond the solve itself::

    overhead = (wall time of the engine - wall time of the bare calls) x slots / jobs

where the bare calls are the same refinements called in as many plain processes
(a ``ProcessPoolExecutor`` of ``slots`` processes, each warmed up), so that the
figure is the engine's cost, not the share of the 2 cores that other sessions left
us.  Also the engine's own cost with a task that does nothing (``echo``, 200 jobs),
where the whole slot time is overhead, and Celery's throughput with 1 worker against
2.  Each side is warmed up first (one job per slot: solver imports, the NLP's
construction); each figure is the best of ``--repeat`` runs.
Targets of issue 14: Celery's overhead under 20 ms per job; 2 workers at least 1.8x
the throughput of 1 on 2 cores.  The machine's load average is printed beside the
figures: other sessions share these 2 cores, so ratios are what to read.  No asserts.

Run: ``.venv/bin/python bench/bench_jobs.py [--jobs 40] [--intervals 20]`` (needs
``redis-server`` on the PATH: Debian's package).
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.backends.celery_backend import CeleryBackend  # noqa: E402
from service.backends.embedded import EmbeddedBackend  # noqa: E402
from service.jobs import JobBackend, JobStore  # noqa: E402
from service.schemas.refinements import RefineRequest  # noqa: E402
from service.tasks import JOB_TASKS, run_refinement_task  # noqa: E402
from tests.service.celery_cluster import Cluster  # noqa: E402
from tests.service.job_tasks import TASKS as TEST_TASKS  # noqa: E402

TARGET_OVERHEAD_MS = 20.0
TARGET_SCALING = 1.8
KINDS = {**JOB_TASKS, **TEST_TASKS}


def refinements(n: int, intervals: int) -> list[dict[str, Any]]:
    """``n`` distinct refinements (the goal moved by a millimetre each: every one solved)."""
    base = copy.deepcopy(RefineRequest.model_config["json_schema_extra"]["examples"][0])
    base["refine"]["intervals"] = intervals
    out = []
    for k in range(n):
        body = copy.deepcopy(base)
        body["goal"]["position"][0] = float(body["goal"]["position"][0]) + 1e-3 * k
        out.append(RefineRequest.model_validate(body).model_dump(mode="json"))
    return out


def _warm(request: dict[str, Any]) -> None:
    run_refinement_task(request)


def _solve(request: dict[str, Any]) -> str:
    return str(run_refinement_task(request)["status"])


def direct(requests: list[dict[str, Any]], processes: int, repeat: int) -> float:
    """Wall seconds of the refinements called in ``processes`` plain processes (the
    best of ``repeat`` runs)."""
    walls = []
    with ProcessPoolExecutor(processes, mp_context=get_context("spawn")) as pool:
        list(pool.map(_warm, requests[:processes] * 2))  # warm-up: imports, the NLP
        for _ in range(repeat):
            started = time.perf_counter()
            statuses = list(pool.map(_solve, requests))
            walls.append(time.perf_counter() - started)
            assert set(statuses) == {"solved"}, statuses
    return min(walls)


def run_all(backend: JobBackend, kind: str, requests: list[dict[str, Any]]) -> float:
    """Wall seconds from the first submit to the last job recorded finished (watched by
    one count query every 5 ms, so that the watching costs the engine nothing)."""
    before = backend.counts()
    started = time.perf_counter()
    for request in requests:
        backend.submit(kind, request)
    while True:
        counts = backend.counts()
        ended = {s: counts[s] - before[s] for s in ("succeeded", "failed", "cancelled")}
        assert ended["failed"] == ended["cancelled"] == 0, ended
        if ended["succeeded"] == len(requests):
            return time.perf_counter() - started
        time.sleep(0.005)


def measure(
    backend: JobBackend, slots: int, work: list[dict[str, Any]], echoes: int, repeat: int
) -> dict[str, float]:
    """The best of ``repeat`` runs (the least disturbed by the machine's other load)."""
    run_all(backend, "refinement", work[:slots])  # warm-up, one job per slot
    run_all(backend, "echo", [{}] * slots)
    walls, echo_walls = [], []
    for _ in range(repeat):
        walls.append(run_all(backend, "refinement", work))
        echo_walls.append(run_all(backend, "echo", [{"k": k} for k in range(echoes)]))
    return {"wall": min(walls), "echo_wall": min(echo_walls)}


def report(name: str, slots: int, n: int, echoes: int, m: dict[str, float], bare: float) -> float:
    """Print one engine's figures; its overhead per job (ms)."""
    overhead = 1e3 * (m["wall"] - bare) * slots / n
    echo_per_slot = 1e3 * m["echo_wall"] * slots / echoes
    print(
        f"{name:<24} {n / m['wall']:6.2f} jobs/s (bare calls {n / bare:6.2f})  "
        f"overhead {overhead:6.1f} ms/job  (engine alone, echo x{echoes}: "
        f"{echo_per_slot:5.1f} ms/job, {echoes / m['echo_wall']:6.1f} jobs/s)"
    )
    return overhead


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=40)
    parser.add_argument("--intervals", type=int, default=20)
    parser.add_argument("--echoes", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each; the best is kept")
    args = parser.parse_args()
    work = refinements(args.jobs, args.intervals)
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores, shared)")

    bare = {k: direct(work, k, args.repeat) for k in (1, 2)}
    print(
        f"bare refine() calls: {1e3 * bare[1] / args.jobs:.1f} ms per solve in 1 process, "
        f"{args.jobs / bare[2]:.2f} solves/s in 2 ({args.intervals} intervals, "
        f"{args.jobs} distinct goals)"
    )

    with tempfile.TemporaryDirectory() as tmp:
        embedded = EmbeddedBackend(JobStore(Path(tmp) / "embedded.sqlite3"), KINDS, workers=2)
        embedded.start()
        try:
            m_embedded = measure(embedded, 2, work, args.echoes, args.repeat)
        finally:
            embedded.shutdown()
        report("embedded, 2 processes", 2, args.jobs, args.echoes, m_embedded, bare[2])

        cluster = Cluster(Path(tmp) / "celery", size=2).start()
        try:
            celery = CeleryBackend(
                JobStore(Path(tmp) / "celery.sqlite3"), KINDS, broker_url=cluster.url
            )
            celery.start()
            try:
                m_two = measure(celery, 2, work, args.echoes, args.repeat)
                overhead = report(
                    "celery, 2 workers x 1", 2, args.jobs, args.echoes, m_two, bare[2]
                )
                cluster.workers[1].stop()
                time.sleep(1.0)
                m_one = measure(celery, 1, work, args.echoes, args.repeat)
                report("celery, 1 worker x 1", 1, args.jobs, args.echoes, m_one, bare[1])
            finally:
                celery.shutdown()
        finally:
            cluster.stop()

    engine = 1e3 * m_two["echo_wall"] * 2 / args.echoes
    scaling = m_one["wall"] / m_two["wall"]
    print(
        f"celery overhead per job: {overhead:.1f} ms (refinements), {engine:.1f} ms (echo); "
        f"target < {TARGET_OVERHEAD_MS:g} ms"
    )
    print(
        f"throughput 2 workers / 1 worker: {scaling:.2f}x (bare calls, 2 processes / 1: "
        f"{bare[1] / bare[2]:.2f}x); target >= {TARGET_SCALING:g}x on 2 cores"
    )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
