# auvplan HTTP service: one uvicorn process, a pool of solver processes, SQLite job
# store on a volume.  The same image runs the Celery workers (`auvplan worker`):
# compose.yaml starts the API, Redis and N workers from it; docs/deployment.md says how
# to build, run, set keys and test it (`make container-test`).
#
#   docker build -t auvplan .
#   docker run -p 127.0.0.1:8000:8000 -v auvplan-data:/data \
#       -e AUVPLAN_API_KEYS=a-long-random-key auvplan
#
# Two stages: the wheel is built from the sources in the first, and only the wheel is
# installed in the second, so the image holds one copy of the code (the installed
# package) and numba's cache, built here, is keyed by the path the service imports.
# BASE_IMAGE: the official image by default; `deploy/base-image.sh` makes a local
# stand-in under the same name where no registry is reachable.
ARG BASE_IMAGE=python:3.11-slim

FROM ${BASE_IMAGE} AS wheel
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
# the build backend from the lock (setuptools, wheel: requirements/build.in)
COPY requirements/runtime.txt ./requirements/
RUN pip install --no-cache-dir --require-hashes -r requirements/runtime.txt
COPY pyproject.toml README.md ./
COPY models ./models
COPY tracking ./tracking
COPY planning ./planning
COPY ocp ./ocp
COPY missions ./missions
COPY service ./service
RUN pip wheel --no-cache-dir --no-deps --no-build-isolation --wheel-dir /wheels .

FROM ${BASE_IMAGE}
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
    NUMBA_CACHE_DIR=/var/cache/auvplan/numba \
    AUVPLAN_RHS_CACHE_DIR=/var/cache/auvplan/rhs

# A C compiler, at run time: the closed-loop verification compiles its right-hand side
# once per vehicle and actuator set (tracking/compiled_rhs.py: the same numbers,
# verification about twice as fast) into AUVPLAN_RHS_CACHE_DIR; without one it flies
# on casadi's virtual machine.  Not pinned: the base image's Debian release fixes the
# version, and a pin breaks at its next point release.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 auvplan \
    && useradd --system --uid 10001 --gid auvplan --home-dir /data --shell /usr/sbin/nologin auvplan \
    && mkdir -p /data \
    && chown auvplan:auvplan /data

# the locked runtime set (exact versions, hash-checked; `make lock` refreshes it), in a
# layer of its own that a source change does not rebuild
COPY requirements/runtime.txt /tmp/runtime.txt
RUN pip install --no-cache-dir --require-hashes -r /tmp/runtime.txt && rm /tmp/runtime.txt
COPY --from=wheel /wheels /tmp/wheels
# From /, so that nothing but the installed package can be imported: the warm-up
# compiles the tracking kernels and solves the example plan (service/warm.py), and
# numba keeps the machine code in NUMBA_CACHE_DIR for the installed files' path (it
# recompiles where the CPU differs from the build machine's: the service may rewrite it).
WORKDIR /
RUN pip install --no-cache-dir --no-deps /tmp/wheels/*.whl \
    && rm -rf /tmp/wheels \
    && python -c "from service.warm import warm_up_task; print(warm_up_task({}))" \
    && mkdir -p "$AUVPLAN_RHS_CACHE_DIR" \
    && chown -R auvplan:auvplan /var/cache/auvplan

USER 10001:10001
WORKDIR /data
VOLUME ["/data"]
EXPOSE 8000

# Healthy = ready (/readyz: the job store, the engine and the warm solver processes);
# probed every second during the start period so that "healthy" follows readiness
# within a second or two (--start-interval, Docker 25 and later; older engines use
# --interval throughout), then every 30 s.
HEALTHCHECK --interval=30s --timeout=5s --start-period=120s --start-interval=1s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('AUVPLAN_PORT', '8000') + '/readyz', timeout=4)"]

CMD ["auvplan", "serve"]
