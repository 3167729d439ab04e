# Stand-in for redis:7-alpine, from Debian bookworm's redis-server (7.0; redis-cli comes with it).
# Built by deploy/smoke.sh only where the official image cannot be pulled.
ARG BASE
FROM ${BASE}
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends redis-server \
    && rm -rf /var/lib/apt/lists/* \
    && redis-server --version
EXPOSE 6379
USER redis
CMD ["redis-server", "--protected-mode", "no"]
