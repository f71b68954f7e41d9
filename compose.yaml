# auvplan past one machine: the API, Redis (Celery's broker and result backend) and
# workers.  One image, built once from the Dockerfile beside this file, runs the API
# and every worker (compose builds nothing, so it cannot build two tags):
#
#   docker build -t auvplan:local .         # AUVPLAN_IMAGE names another tag
#   docker compose up -d                    # the API on 127.0.0.1:8000, Redis, 2 workers
#   docker compose up -d --scale worker=6   # 6 workers (on this host)
#
# The API is published on the loopback only; to open it to the network, say so:
#   AUVPLAN_PUBLISH_HOST=0.0.0.0 docker compose up -d   (AUVPLAN_PUBLISH_PORT: 8000)
# and set API keys (docs/deployment.md): every endpoint but /healthz, /readyz and the
# docs then needs `Authorization: Bearer KEY`, and each key sees only its own jobs:
#   AUVPLAN_API_KEYS=key-one,key-two docker compose up -d
# or a file of SHA-256 digests, one a line (`printf %s KEY | sha256sum`), mounted in
# the api service and named by AUVPLAN_API_KEYS_FILE (see the commented lines below).
#
# Workers on other machines run the same image with `auvplan worker` and
# AUVPLAN_BROKER_URL pointing at this Redis (docs/jobs.md).  The API must stay one
# process (it owns the job table, /data/jobs.sqlite3 on the jobs-data volume).
# Linted by dclint and validated against the Compose schema (make lint-compose).

# The API and every worker must agree on these (the job time limit sets the broker's
# visibility timeout and each job's hard limit).
x-auvplan-env: &auvplan-env
  AUVPLAN_JOBS_BACKEND: celery
  AUVPLAN_BROKER_URL: redis://redis:6379/0
  AUVPLAN_JOB_TIME_LIMIT_S: "300"
  AUVPLAN_WORKER_LEASE_S: "10"
  AUVPLAN_LOG_JSON: "true"

name: auvplan

services:
  api:
    image: ${AUVPLAN_IMAGE:-auvplan:local}
    depends_on:
      redis:
        condition: service_healthy
    volumes:
      - jobs-data:/data
      # - ./api-keys.sha256:/run/secrets/api-keys.sha256:ro
    environment:
      <<: *auvplan-env
      AUVPLAN_PLAN_WORKERS: "2"
      AUVPLAN_API_KEYS: ${AUVPLAN_API_KEYS:-}
      # AUVPLAN_API_KEYS_FILE: /run/secrets/api-keys.sha256
      AUVPLAN_MAX_JOBS_PER_KEY: ${AUVPLAN_MAX_JOBS_PER_KEY:-20}
    ports:
      - target: 8000
        host_ip: ${AUVPLAN_PUBLISH_HOST:-127.0.0.1}
        published: ${AUVPLAN_PUBLISH_PORT:-8000}
    command: ["auvplan", "serve"]
    restart: unless-stopped
    healthcheck:
      # ready: the job table answers, Redis is reachable, the solver processes are warm
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 120s
      # probed every second until healthy: "healthy" follows readiness within a second
      start_interval: 1s
    pull_policy: never

  redis:
    image: redis:7.2-alpine
    volumes:
      - redis-data:/data
    # append-only file: queued jobs and results survive a restart of Redis
    command: ["redis-server", "--appendonly", "yes", "--maxmemory-policy", "noeviction"]
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 10s
      timeout: 3s
      retries: 5
      start_period: 5s
      start_interval: 1s

  worker:
    # the api service's image, never pulled
    image: ${AUVPLAN_IMAGE:-auvplan:local}
    depends_on:
      redis:
        condition: service_healthy
    environment:
      <<: *auvplan-env
    # one pool process per worker container: scale containers, not processes
    command: ["auvplan", "worker", "--concurrency", "1"]
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "auvplan", "worker", "--check"]
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 60s
      start_interval: 2s
    deploy:
      replicas: 2
    pull_policy: never
    # a warm shutdown waits for the running job; past this it is killed and the job
    # runs again elsewhere (acks late)
    stop_grace_period: 60s

volumes:
  redis-data:
  jobs-data:
