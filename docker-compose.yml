# The scale-out: one API, N Celery workers, Redis between them.
#   docker compose up --build --scale worker=3
# The API answers on http://localhost:8000 (docs at /docs). Jobs (POST /v1/jobs) go through Redis to the
# workers; the synchronous endpoints (POST /v1/quadmesh, /v1/fields) run in the API container's own pool.
services:
  redis:
    image: redis:7-alpine
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10

  api:
    build: .
    image: quadfield:local
    command: ["quadfield", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "8000:8000"
    environment:
      QUADFIELD_REDIS_URL: redis://redis:6379/0
      QUADFIELD_WORKERS: "2"
    volumes:
      - api-data:/data
    depends_on:
      redis:
        condition: service_healthy

  worker:
    image: quadfield:local
    build: .
    command: ["quadfield", "worker", "--concurrency", "2"]
    environment:
      QUADFIELD_REDIS_URL: redis://redis:6379/0
    depends_on:
      redis:
        condition: service_healthy

volumes:
  api-data:
