"""A real Redis and real Celery workers, started by the tests as subprocesses.

``redis-server`` (Debian's package; ``.ci/run`` installs it) listens on a free
loopback port with persistence off; each worker is ``auvplan worker`` in its own
process group, so that a test can kill the whole worker (main and pool processes)
at once, as a machine that disappears would.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import redis

from service.backends.celery_app import worker_key
from tests.ci import in_ci
from tests.service.live import REPO, free_port

REDIS_SERVER = shutil.which("redis-server")
# Skipped where redis-server is missing, except in CI (CI=true), where .ci/run installs
# it: there a missing Redis fails the tests instead of hiding them.
needs_redis = pytest.mark.skipif(
    REDIS_SERVER is None and not in_ci(),
    reason="redis-server is not installed (apt-get install redis-server)",
)
# The job kinds of the tests' workers (tests.service.job_tasks) beside the real ones.
TEST_TASKS = "tests.service.job_tasks:TASKS"


class RedisServer:
    """``redis-server`` on 127.0.0.1 and a free port, in ``workdir``."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.port = free_port()
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> RedisServer:
        if REDIS_SERVER is None:  # only reached under CI=true (needs_redis skips elsewhere)
            pytest.fail("redis-server is not installed; CI=true, so the Celery tests may not skip")
        self.workdir.mkdir(parents=True, exist_ok=True)
        log = open(self.workdir / "redis.log", "ab")  # noqa: SIM115 - closed below
        self.process = subprocess.Popen(
            [
                REDIS_SERVER,
                "--port",
                str(self.port),
                "--bind",
                "127.0.0.1",
                "--save",
                "",
                "--appendonly",
                "no",
                "--dir",
                str(self.workdir),
                "--protected-mode",
                "yes",
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()
        client = redis.Redis(port=self.port, socket_connect_timeout=1)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if client.ping():
                    return self
            except redis.ConnectionError:
                time.sleep(0.05)
        raise RuntimeError(
            f"redis-server did not answer: {(self.workdir / 'redis.log').read_text()}"
        )

    def client(self) -> redis.Redis:
        return redis.Redis(port=self.port)

    def stop(self) -> None:
        if self.process is not None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            self.process = None


class CeleryWorker:
    """``python -m service.cli worker`` with ``concurrency`` pool processes."""

    def __init__(
        self,
        broker_url: str,
        name: str,
        log_dir: Path,
        *,
        concurrency: int = 1,
        env: dict[str, str] | None = None,
    ) -> None:
        self.broker_url = broker_url
        self.name = name
        self.concurrency = concurrency
        self.log_path = log_dir / f"{name.split('@')[0]}.log"
        self.env = {
            **os.environ,
            "PYTHONPATH": str(REPO),
            "AUVPLAN_EXTRA_JOB_TASKS": TEST_TASKS,
            "AUVPLAN_WORKER_LEASE_S": "3",
            "AUVPLAN_LOG_JSON": "false",
            **(env or {}),
        }
        self.process: subprocess.Popen[bytes] | None = None

    def start(self, timeout_s: float = 90.0) -> CeleryWorker:
        log = open(self.log_path, "ab")  # noqa: SIM115 - closed below
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "service.cli",
                "worker",
                "--broker-url",
                self.broker_url,
                "--concurrency",
                str(self.concurrency),
                "--name",
                self.name,
            ],
            cwd=REPO,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()
        client = redis.Redis.from_url(self.broker_url)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"worker exited: {self.log_path.read_text()[-3000:]}")
            if client.exists(worker_key(self.name)) and self.pool_pids():
                return self
            time.sleep(0.1)
        self.kill()
        raise RuntimeError(f"worker not ready: {self.log_path.read_text()[-3000:]}")

    def pool_pids(self) -> list[int]:
        """The worker's pool processes (children of its main process)."""
        if self.process is None:
            return []
        try:
            out = subprocess.run(
                ["ps", "-o", "pid=", "--ppid", str(self.process.pid)],
                capture_output=True,
                text=True,
                check=False,
            ).stdout
        except OSError:
            return []
        return [int(p) for p in out.split()]

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def kill(self) -> None:
        """The whole worker at once (main and pool processes): a machine that vanished."""
        if self.process is None:
            return
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait(timeout=10)
        self.process = None

    def stop(self) -> None:
        """A warm shutdown (SIGTERM), then a kill if it lingers."""
        if self.process is None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            pass
        self.kill()


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie has exited but is not reaped yet
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


class Cluster:
    """One Redis and ``size`` workers of one pool process each."""

    def __init__(self, workdir: Path, size: int = 2, env: dict[str, str] | None = None) -> None:
        self.workdir = workdir
        self.redis = RedisServer(workdir / "redis")
        self.workers = [
            CeleryWorker("", f"w{k + 1}@{socket.gethostname()}", workdir, env=env)
            for k in range(size)
        ]

    @property
    def url(self) -> str:
        return self.redis.url

    def start(self) -> Cluster:
        self.redis.start()
        for worker in self.workers:
            worker.broker_url = self.url
        self.ensure()
        return self

    def ensure(self) -> None:
        """Every worker running (a test may have killed one)."""
        for worker in self.workers:
            if not worker.alive:
                worker.start()

    def worker_named(self, nodename: str) -> CeleryWorker:
        return next(w for w in self.workers if w.name == nodename)

    def stop(self) -> None:
        for worker in self.workers:
            worker.stop()
        self.redis.stop()


def worker_of(job_worker: str | None) -> tuple[str, int]:
    """``"w1@host pid 123"`` (the job table's ``worker``) to the nodename and the pid."""
    assert job_worker is not None
    name, _, pid = job_worker.rpartition(" pid ")
    return name, int(pid)
