# Stand-in for python:3.11-slim, from Debian bookworm's python3.11: a venv at /opt/python is first on
# PATH, so `python` and `pip` install system-wide as they do in the official image.
# Built by deploy/smoke.sh only where the official image cannot be pulled.
ARG BASE
FROM ${BASE}
COPY ca/ /usr/local/share/ca-certificates/
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        ca-certificates python3.11 python3.11-venv \
    && rm -rf /var/lib/apt/lists/* \
    && python3.11 -m venv /opt/python \
    && printf '[global]\ncert = /etc/ssl/certs/ca-certificates.crt\n' > /etc/pip.conf \
    && /opt/python/bin/python --version && /opt/python/bin/pip --version
ENV LANG=C.UTF-8 \
    PATH=/opt/python/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
CMD ["python3"]
