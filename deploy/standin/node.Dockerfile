# Stand-in for node:20-slim, from Debian's nodejs and npm (trixie: Node 20.19, which the viewer's
# Vite 7 needs). Built by deploy/smoke.sh only where the official image cannot be pulled.
ARG BASE
FROM ${BASE}
COPY ca/ /usr/local/share/ca-certificates/
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ca-certificates nodejs npm \
    && rm -rf /var/lib/apt/lists/* \
    && node --version && npm --version
ENV LANG=C.UTF-8 \
    NODE_EXTRA_CA_CERTS=/etc/ssl/certs/ca-certificates.crt
CMD ["node"]
