"""What a Celery worker of auvplan does beside running tasks: its heartbeat and claims.

The worker's main process (never a pool process, which may sit in a solver that
holds the GIL) writes its heartbeat key every ``lease_s / 4`` with an expiry of
``lease_s``: the key exists while the worker lives, and lapses ``lease_s`` after the
worker (or its machine, or its network) is gone.  When the main process receives a
job's message it notes itself as the job's owner, so that a job held by a vanished
worker is noticed even before it started.  The API reads both
(:mod:`service.backends.celery_backend`) and sends a lost job again.

Each start of a worker draws a random *start id*, carried by its heartbeat and by
the owner keys it writes.  A worker restarted under the same name (Docker restarts a
container's main process as pid 1 on the same hostname, so ``auvplan-1@HOST`` again)
renews the same heartbeat key, but with a new start id: the API compares the two and
sends again the jobs of the previous start at once, instead of waiting for Redis's
visibility timeout (11 minutes with the default limits).
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import socket
import threading
import time
from typing import Any

from celery.signals import task_received, worker_process_init, worker_ready, worker_shutdown

from service.backends.celery_app import (
    JOB_KEYS_TTL_S,
    TASK_NAME,
    AuvplanCelery,
    owner_key,
    owner_value,
    redis_client,
    set_worker_start_id,
    worker_key,
    worker_start_id,
)
from service.solver_processes import mark_disposable, preload

logger = logging.getLogger("service.worker")


def default_nodename() -> str:
    """Unique per worker, also for several workers on one host."""
    return f"auvplan-{os.getpid()}@{socket.gethostname()}"


class Heartbeat:
    """A thread of the worker's main process that keeps ``worker_key(nodename)`` alive."""

    def __init__(
        self,
        url: str,
        nodename: str,
        lease_s: float,
        concurrency: int,
        start_id: str | None = None,
    ) -> None:
        self.url = url
        self.start_id = start_id
        self.nodename = nodename
        self.lease_s = lease_s
        self.concurrency = concurrency
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def beat(self) -> None:
        value = json.dumps(
            {
                "host": socket.gethostname(),
                "pid": os.getpid(),
                "concurrency": self.concurrency,
                "start": self.start_id,
                "at": time.time(),
            }
        )
        redis_client(self.url).set(worker_key(self.nodename), value, px=int(self.lease_s * 1000))

    def _loop(self) -> None:
        while not self._stop.wait(self.lease_s / 4):
            try:
                self.beat()
            except Exception:  # noqa: BLE001 - a missed beat is retried; the lease covers it
                logger.warning("heartbeat not written", exc_info=True)

    def start(self) -> None:
        self.beat()
        self._thread = threading.Thread(target=self._loop, daemon=True, name="auvplan-heartbeat")
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        try:
            client = redis_client(self.url)
            key = worker_key(self.nodename)
            # only our own beat: a newer start under this name may have written it
            raw = client.get(key)
            if raw is not None and json.loads(raw).get("start") == self.start_id:
                client.delete(key)
        except Exception:  # noqa: BLE001 - the key expires anyway
            pass


def install_worker_hooks(app: AuvplanCelery, *, lease_s: float, concurrency: int) -> None:
    """Connect the heartbeat, the owner claims and the solver preload to the worker's
    signals (call once, in the worker command, before the worker starts).  Draws this
    start's id, which the pool processes inherit when they fork."""
    heartbeats: list[Heartbeat] = []
    start_id = secrets.token_hex(8)
    set_worker_start_id(start_id)

    @worker_ready.connect(weak=False)
    def _ready(sender: Any = None, **_: Any) -> None:
        beat = Heartbeat(app.result_url, str(sender.hostname), lease_s, concurrency, start_id)
        beat.start()
        heartbeats.append(beat)
        logger.info(
            "worker ready", extra={"worker": beat.nodename, "start": start_id, "lease_s": lease_s}
        )

    @worker_shutdown.connect(weak=False)
    def _shutdown(**_: Any) -> None:
        for beat in heartbeats:
            beat.stop()

    @task_received.connect(weak=False)
    def _received(request: Any = None, **_: Any) -> None:
        if request is None or request.name != TASK_NAME:
            return
        try:
            redis_client(app.result_url).set(
                owner_key(request.id),
                owner_value(str(request.hostname), worker_start_id()),
                ex=JOB_KEYS_TTL_S,
            )
        except Exception:  # noqa: BLE001 - the task notes its owner again when it starts
            logger.warning("owner not noted", exc_info=True)

    @worker_process_init.connect(weak=False)
    def _preload(**_: Any) -> None:
        mark_disposable()  # a pool process may die: the worker replaces it
        preload(app.job_tasks)
