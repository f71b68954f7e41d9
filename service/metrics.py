"""Prometheus metrics of one app (its own registry: no import-time singletons).

* ``auvplan_http_requests_total{method, route, status}`` and
  ``auvplan_http_request_duration_seconds{method, route}``: every request, by
  route template (``/v1/refinements/{job_id}``), so ids do not explode the labels.
* ``auvplan_solve_duration_seconds{kind, status}`` and ``auvplan_solves_total``:
  synchronous plans and asynchronous jobs, by outcome.
* ``auvplan_jobs{state}``: jobs queued and running (read from the store at scrape).
"""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST

CONTENT_TYPE = CONTENT_TYPE_LATEST

_LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10)
_SOLVE_BUCKETS = (0.001, 0.01, 0.05, 0.1, 0.5, 1, 2, 5, 10, 30, 60, 120, 300, 600)


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        self.requests = Counter(
            "auvplan_http_requests",
            "HTTP requests answered",
            ("method", "route", "status"),
            registry=self.registry,
        )
        self.latency = Histogram(
            "auvplan_http_request_duration_seconds",
            "Time to answer an HTTP request",
            ("method", "route"),
            buckets=_LATENCY_BUCKETS,
            registry=self.registry,
        )
        self.solve_time = Histogram(
            "auvplan_solve_duration_seconds",
            "Time of one solve (plan, survey, refinement job)",
            ("kind", "status"),
            buckets=_SOLVE_BUCKETS,
            registry=self.registry,
        )
        self.solves = Counter(
            "auvplan_solves", "Solves by outcome", ("kind", "status"), registry=self.registry
        )
        self.jobs = Gauge("auvplan_jobs", "Jobs by state", ("state",), registry=self.registry)
        self.workers = Gauge(
            "auvplan_solver_processes", "Solver processes alive", registry=self.registry
        )

    def observe_request(self, method: str, route: str, status: int, seconds: float) -> None:
        self.requests.labels(method, route, str(status)).inc()
        self.latency.labels(method, route).observe(seconds)

    def observe_solve(self, kind: str, status: str, seconds: float) -> None:
        self.solves.labels(kind, status).inc()
        self.solve_time.labels(kind, status).observe(seconds)

    def render(self, job_counts: dict[str, int], workers_alive: int) -> bytes:
        for state, count in job_counts.items():
            self.jobs.labels(state).set(count)
        self.workers.set(workers_alive)
        return generate_latest(self.registry)
