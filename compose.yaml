# auvplan past one machine: the API, Redis (Celery's broker and result backend) and
# workers, all but Redis built from the Dockerfile beside this file (one image: the
# second build is all cache hits).
#
#   docker compose up -d --build            # the API on :8000, Redis, 2 workers
#   docker compose up -d --scale worker=6   # 6 workers (on this host)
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
    build: .
    depends_on:
      redis:
        condition: service_healthy
    volumes:
      - jobs-data:/data
    environment:
      <<: *auvplan-env
      AUVPLAN_PLAN_WORKERS: "2"
    ports:
      - '0.0.0.0:8000:8000'
    command: ["auvplan", "serve"]
    restart: unless-stopped
    healthcheck:
      # ready: the job table answers and Redis is reachable
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 20s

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

  worker:
    build: .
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
      start_period: 30s
    deploy:
      replicas: 2
    # a warm shutdown waits for the running job; past this it is killed and the job
    # runs again elsewhere (acks late)
    stop_grace_period: 60s

volumes:
  redis-data:
  jobs-data:
