# Override for a Docker daemon without a bridge network (`dockerd --bridge=none`, as in a sandbox that
# has no iptables): every container shares the host's network, so the services find each other on
# 127.0.0.1 and each binds 127.0.0.1 only, on ports chosen by the caller (deploy/smoke.sh picks free ones).
#   docker compose -f docker-compose.yml -f deploy/compose.hostnet.yml ...
# The base file's published port does nothing under host networking (Docker discards it).
services:
  redis:
    network_mode: host
    command: ["redis-server", "--save", "", "--appendonly", "no",
              "--bind", "127.0.0.1", "--port", "${QUADFIELD_REDIS_PORT:-6379}"]
    healthcheck:
      test: ["CMD", "redis-cli", "-h", "127.0.0.1", "-p", "${QUADFIELD_REDIS_PORT:-6379}", "ping"]

  api:
    network_mode: host
    build:
      network: host
    command: ["quadfield", "serve", "--host", "127.0.0.1", "--port", "${QUADFIELD_API_PORT:-8000}"]
    environment:
      QUADFIELD_PORT: "${QUADFIELD_API_PORT:-8000}"
      QUADFIELD_REDIS_URL: "redis://127.0.0.1:${QUADFIELD_REDIS_PORT:-6379}/0"

  worker:
    network_mode: host
    environment:
      QUADFIELD_REDIS_URL: "redis://127.0.0.1:${QUADFIELD_REDIS_PORT:-6379}/0"
