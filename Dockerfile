# quadfield service image: the API (`quadfield serve`) or a Celery worker (`quadfield worker`).
# Build: docker build -t quadfield:local .      Run: docker run -p 127.0.0.1:8000:8000 quadfield:local
# Scale-out with Redis: docker compose build && docker compose up --scale worker=3 (docker-compose.yml, docs/deployment.md).
#
# Build arguments (defaults are the public images and the PyTorch CPU index):
#   NODE_IMAGE, PYTHON_IMAGE  base images of the viewer stage and the service (deploy/smoke.sh passes
#                             stand-ins built from Debian packages where no image registry is reachable)
#   TORCH_INDEX_URL           the index torch (and only torch's step) is installed from
#   TORCH_FIND_LINKS          optional extra --find-links location (a URL or directory listing wheels),
#                             e.g. a local server holding a CPU torch wheel at the pinned version
ARG NODE_IMAGE=node:20-slim
ARG PYTHON_IMAGE=python:3.11-slim

# --- the web viewer (three.js), built into service/static/ -------------------------------------
FROM ${NODE_IMAGE} AS viewer
WORKDIR /src/viewer
COPY viewer/package.json viewer/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY viewer/ ./
RUN npm run build

# --- the Python service ---------------------------------------------------------------------------
FROM ${PYTHON_IMAGE}
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ARG TORCH_FIND_LINKS=
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
# libgomp: OpenMP of torch/libigl; libgl1 + libglib2.0-0: pymeshlab's Qt-free runtime needs them
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml constraints.txt README.md ./
# CPU-only torch first, at the version constraints.txt pins (PyPI's default Linux wheel is the CUDA build);
# by default from https://download.pytorch.org/whl/cpu
RUN pip install -c constraints.txt --index-url "${TORCH_INDEX_URL}" \
        ${TORCH_FIND_LINKS:+--find-links "${TORCH_FIND_LINKS}"} torch \
    && python -c "import torch; print('torch', torch.__version__)"
COPY core/ core/
COPY service/ service/
COPY training/ training/
COPY --from=viewer /src/service/static/ service/static/
RUN pip install -c constraints.txt --extra-index-url "${TORCH_INDEX_URL}" \
        ${TORCH_FIND_LINKS:+--find-links "${TORCH_FIND_LINKS}"} . \
    && python -c "import torch; print('torch', torch.__version__)"
# the shipped checkpoints (models/default.pt, the frame-field network; models/orientation.pt, the axes) and their model card
COPY models/ /app/models/

RUN useradd --create-home --uid 10001 quadfield \
    && mkdir -p /data \
    && chown quadfield:quadfield /data
USER quadfield
ENV QUADFIELD_HOST=0.0.0.0 \
    QUADFIELD_PORT=8000 \
    QUADFIELD_DATA_DIR=/data \
    QUADFIELD_CHECKPOINT=/app/models/default.pt \
    OMP_NUM_THREADS=1
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/healthz' % os.environ.get('QUADFIELD_PORT', '8000'), timeout=4)" || exit 1
CMD ["quadfield", "serve"]
