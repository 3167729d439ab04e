# The scale-out: one API, N Celery workers, Redis between them.
#   docker compose build                  # builds quadfield:local once (only `api` has a build section)
#   docker compose up -d --scale worker=3
# The API answers on http://127.0.0.1:8000 (docs at /docs); set QUADFIELD_BIND=0.0.0.0 to publish it on
# every interface. Jobs (POST /v1/jobs) go through Redis to the workers, which return the results through
# Redis too (no shared volume); the synchronous endpoints (POST /v1/quadmesh, /v1/fields) run in the API
# container's own pool.
# Image and build settings come from the environment (defaults: the public images):
#   QUADFIELD_NODE_IMAGE, QUADFIELD_PYTHON_IMAGE, QUADFIELD_REDIS_IMAGE, QUADFIELD_TORCH_INDEX_URL,
#   QUADFIELD_TORCH_FIND_LINKS, QUADFIELD_IMAGE (the tag both services run).
# A daemon without a bridge network (dockerd --bridge=none) needs deploy/compose.hostnet.yml on top;
# deploy/smoke.sh does all of this and smoke-tests the stack (docs/deployment.md).
services:
  redis:
    image: ${QUADFIELD_REDIS_IMAGE:-redis:7-alpine}
    command: ["redis-server", "--save", "", "--appendonly", "no", "--protected-mode", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10

  api:
    build:
      context: .
      args:
        NODE_IMAGE: ${QUADFIELD_NODE_IMAGE:-node:20-slim}
        PYTHON_IMAGE: ${QUADFIELD_PYTHON_IMAGE:-python:3.11-slim}
        TORCH_INDEX_URL: ${QUADFIELD_TORCH_INDEX_URL:-https://download.pytorch.org/whl/cpu}
        TORCH_FIND_LINKS: ${QUADFIELD_TORCH_FIND_LINKS:-}
    image: ${QUADFIELD_IMAGE:-quadfield:local}
    command: ["quadfield", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "${QUADFIELD_BIND:-127.0.0.1}:8000:8000"
    environment:
      QUADFIELD_REDIS_URL: redis://redis:6379/0
      QUADFIELD_WORKERS: "2"
    volumes:
      - api-data:/data
    depends_on:
      redis:
        condition: service_healthy

  worker:
    # the image `api` builds: never built nor pulled here
    image: ${QUADFIELD_IMAGE:-quadfield:local}
    pull_policy: never
    command: ["quadfield", "worker", "--concurrency", "2"]
    healthcheck:
      disable: true  # the image's HEALTHCHECK probes the API's /healthz, which a worker does not serve
    environment:
      QUADFIELD_REDIS_URL: redis://redis:6379/0
    depends_on:
      redis:
        condition: service_healthy

volumes:
  api-data:
