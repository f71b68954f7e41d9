# auvplan HTTP service: one uvicorn process, a pool of solver processes, SQLite job
# store on a volume.  Build: docker build -t auvplan .  Run: see README.md.
# The same image runs the Celery workers (`auvplan worker`): compose.yaml starts the
# API, Redis and N workers; docs/jobs.md says how to spread workers over machines.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg \
    MPLCONFIGDIR=/tmp/matplotlib \
    AUVPLAN_HOST=0.0.0.0 \
    AUVPLAN_PORT=8000 \
    AUVPLAN_DB_PATH=/data/jobs.sqlite3 \
    AUVPLAN_WORKERS=2 \
    NUMBA_CACHE_DIR=/app/.numba-cache \
    AUVPLAN_RHS_CACHE_DIR=/app/.rhs-cache

# a C compiler: the closed-loop verification compiles its right-hand side once per
# vehicle and actuator set (tracking/compiled_rhs.py: the same numbers, verification
# about twice as fast); without one it flies on casadi's virtual machine.  Not pinned:
# the base image's Debian release fixes the version, and a pin breaks at its next point
# release
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 auvplan \
    && useradd --system --uid 10001 --gid auvplan --home-dir /app --shell /usr/sbin/nologin auvplan \
    && mkdir -p /data \
    && chown auvplan:auvplan /data

WORKDIR /app
# the locked runtime set first (exact versions, hash-checked; `make lock` refreshes it),
# in a layer of its own that a source change does not rebuild
COPY requirements/runtime.txt ./requirements/
RUN pip install --no-cache-dir --require-hashes -r requirements/runtime.txt
COPY pyproject.toml README.md ./
COPY models ./models
COPY tracking ./tracking
COPY planning ./planning
COPY ocp ./ocp
COPY missions ./missions
COPY service ./service
# the tracking kernels compiled at build time into a cache the service may rewrite
# (numba recompiles where the CPU differs from the build machine's)
RUN pip install --no-cache-dir --no-deps --no-build-isolation . \
    && python -c "import tracking.kernels as k; k.warm_up()" \
    && mkdir -p /app/.rhs-cache \
    && chown -R auvplan:auvplan /app/.numba-cache /app/.rhs-cache

USER 10001:10001
VOLUME ["/data"]
EXPOSE 8000

HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('AUVPLAN_PORT', '8000') + '/healthz', timeout=4)"]

CMD ["auvplan", "serve"]
