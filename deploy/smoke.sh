#!/usr/bin/env bash
# Build the quadfield image once, bring up the compose stack (api, worker, redis), smoke-test the job API
# through Redis and a Celery worker (deploy/smoke_client.py), and tear the stack down.
#
#   deploy/smoke.sh [--keep] [--rebuild-standins] [--ref REV]
#
# Exit status: 0 passed, 1 failed, 3 Docker cannot be had here (not root, no apt-get, dockerd does not start).
# --keep leaves the stack (and a dockerd it started) running; --ref REV builds a commit instead of the
# working tree (`git archive REV` into deploy/.build/src-SHA, whose own deploy/smoke.sh then runs).
# Where it can, it makes its own Docker: it installs Debian's docker.io and docker-compose (as root, with
# apt-get) and starts `dockerd --iptables=false --bridge=none` when no daemon answers, and stops that
# daemon again at the end. A daemon without a bridge network gets deploy/compose.hostnet.yml on top of
# docker-compose.yml (host networking; api and redis bind 127.0.0.1 on free ports).
# When the default base images (node:20-slim, python:3.11-slim, redis:7-alpine) cannot be pulled, it
# builds stand-ins from Debian packages (debootstrap + docker import + deploy/standin/*.Dockerfile).
# When download.pytorch.org cannot be reached, torch comes from a local wheel at the version
# constraints.txt pins (pip's find-links directories), served on 127.0.0.1 to the host-networked build.
#
# Settings (environment): QUADFIELD_SMOKE_HOSTNET=1|0 (default: auto), QUADFIELD_SMOKE_TIMEOUT (job wait, s),
# QUADFIELD_TORCH_WHEEL_DIR (where to look for the torch wheel first), QUADFIELD_DEBIAN_MIRROR,
# QUADFIELD_DOCKERD_STORAGE (overlay2, falling back to vfs). Noisy output goes to deploy/.build/*.log.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${QUADFIELD_SMOKE_BUILD_DIR:-$REPO/deploy/.build}"
PROJECT=quadfield-smoke
KEEP=0
REBUILD_STANDINS=0
REF=""
PASS_ON=()
while [ $# -gt 0 ]; do
  case "$1" in
    --keep) KEEP=1; PASS_ON+=("$1") ;;
    --rebuild-standins) REBUILD_STANDINS=1; PASS_ON+=("$1") ;;
    --ref) REF="${2:?--ref needs a revision}"; shift ;;
    --ref=*) REF="${1#--ref=}" ;;
    -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
    *) echo "unknown argument: $1" >&2; exit 2 ;;
  esac
  shift
done
mkdir -p "$BUILD"
cd "$REPO"

T0=$(date +%s)
log() { echo "[smoke $(date +%H:%M:%S) +$(( $(date +%s) - T0 ))s] $*"; }

if [ -n "$REF" ]; then
  SHA="$(git -C "$REPO" rev-parse --verify "$REF^{commit}")"
  SRC="$BUILD/src-${SHA:0:12}"
  rm -rf "$SRC"; mkdir -p "$SRC"
  git -C "$REPO" archive "$SHA" | tar -x -C "$SRC"
  log "building $REF ($SHA), not the working tree: git archive into ${SRC#"$REPO"/}"
  export QUADFIELD_SMOKE_BUILD_DIR="$BUILD" QUADFIELD_SMOKE_FROM="$REF ($SHA)"
  exec bash "$SRC/deploy/smoke.sh" "${PASS_ON[@]}"
fi
if [ -n "${QUADFIELD_SMOKE_FROM:-}" ]; then log "building $REPO: git archive of $QUADFIELD_SMOKE_FROM"
else log "building $REPO (the working tree; $(git -C "$REPO" rev-parse --short HEAD 2>/dev/null || echo 'no git')$(git -C "$REPO" status --porcelain 2>/dev/null | grep -q . && echo ', with uncommitted changes'))"
fi
die() { log "FAIL: $*"; exit 1; }
# exit 3: Docker cannot be had here at all (tests/test_service_deploy.py skips on it rather than failing)
unavailable() { log "UNAVAILABLE: $*"; exit 3; }
# run a noisy command with its output in deploy/.build/NAME.log; on failure show the log's tail
quiet() {
  local name="$1"; shift
  if ! "$@" >"$BUILD/$name.log" 2>&1; then
    log "'$*' failed; the last lines of deploy/.build/$name.log:"
    tail -n 40 "$BUILD/$name.log" | sed 's/^/    | /'
    return 1
  fi
}
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
as_root() { [ "$(id -u)" -eq 0 ]; }

DOCKERD_PID=""
HTTP_PID=""
STACK_UP=0
cleanup() {
  local rc=$?
  set +e
  if [ "$STACK_UP" = 1 ] && [ "$KEEP" = 0 ]; then
    log "tearing the stack down"
    compose logs --no-color >"$BUILD/stack.log" 2>&1
    compose down -v --remove-orphans >>"$BUILD/compose-down.log" 2>&1 && log "stack down (its logs: deploy/.build/stack.log)"
  fi
  [ -n "$HTTP_PID" ] && kill "$HTTP_PID" 2>/dev/null
  if [ -n "$DOCKERD_PID" ] && [ "$KEEP" = 0 ]; then
    log "stopping the dockerd this script started (pid $DOCKERD_PID)"
    kill "$DOCKERD_PID" 2>/dev/null
    for _ in $(seq 30); do kill -0 "$DOCKERD_PID" 2>/dev/null || break; sleep 1; done
  fi
  if [ "$rc" = 0 ]; then log "SMOKE TEST PASSED in $(( $(date +%s) - T0 )) s"
  elif [ "$rc" = 3 ]; then log "SMOKE TEST NOT RUN: no Docker here (exit 3)"
  else log "SMOKE TEST FAILED (exit $rc)"; fi
  exit "$rc"
}
trap cleanup EXIT

# --- Docker: the client, a daemon, compose ---------------------------------------------------------
apt_install() {
  as_root && command -v apt-get >/dev/null || unavailable "need $* (apt-get as root is not available here)"
  if [ ! -f "$BUILD/.apt-updated" ]; then quiet apt-update apt-get update && touch "$BUILD/.apt-updated"; fi
  log "apt-get install $*"
  DEBIAN_FRONTEND=noninteractive quiet apt-install apt-get install -y --no-install-recommends "$@" \
    || unavailable "apt-get install $* failed"
}

if ! command -v dockerd >/dev/null || ! command -v docker >/dev/null; then apt_install docker.io; fi
if ! docker info >/dev/null 2>&1; then
  as_root || unavailable "no Docker daemon answers and this is not root, so none can be started"
  for driver in ${QUADFIELD_DOCKERD_STORAGE:-overlay2 vfs}; do
    log "starting dockerd --iptables=false --bridge=none --storage-driver=$driver"
    dockerd --iptables=false --bridge=none --storage-driver="$driver" \
      --pidfile "$BUILD/dockerd.pid" >"$BUILD/dockerd.log" 2>&1 &
    DOCKERD_PID=$!
    for _ in $(seq 60); do
      docker info >/dev/null 2>&1 && break
      kill -0 "$DOCKERD_PID" 2>/dev/null || break
      sleep 1
    done
    if docker info >/dev/null 2>&1; then break; fi
    log "dockerd did not come up with $driver (deploy/.build/dockerd.log):"; tail -n 5 "$BUILD/dockerd.log" | sed 's/^/    | /'
    kill "$DOCKERD_PID" 2>/dev/null; wait "$DOCKERD_PID" 2>/dev/null; DOCKERD_PID=""
  done
  [ -n "$DOCKERD_PID" ] || unavailable "dockerd does not start here (deploy/.build/dockerd.log)"
fi
log "docker: client $(docker version -f '{{.Client.Version}}' 2>/dev/null), daemon $(docker version -f '{{.Server.Version}}') ($(docker info -f '{{.Driver}}') storage)"

if docker compose version >/dev/null 2>&1; then COMPOSE=(docker compose)
else
  command -v docker-compose >/dev/null || apt_install docker-compose
  COMPOSE=(docker-compose)
fi
log "compose: $("${COMPOSE[@]}" version 2>/dev/null | head -n 1)"

# host networking when the daemon has no bridge network (dockerd --bridge=none)
if [ -z "${QUADFIELD_SMOKE_HOSTNET:-}" ]; then
  if docker network inspect bridge >/dev/null 2>&1; then QUADFIELD_SMOKE_HOSTNET=0; else QUADFIELD_SMOKE_HOSTNET=1; fi
fi
COMPOSE_FILES=(-f docker-compose.yml)
BUILD_NET=()
if [ "$QUADFIELD_SMOKE_HOSTNET" = 1 ]; then
  COMPOSE_FILES+=(-f deploy/compose.hostnet.yml)
  BUILD_NET=(--network host)
  export QUADFIELD_API_PORT="${QUADFIELD_API_PORT:-$(free_port)}" QUADFIELD_REDIS_PORT="${QUADFIELD_REDIS_PORT:-$(free_port)}"
  API_URL="http://127.0.0.1:$QUADFIELD_API_PORT"
  log "no bridge network: host networking (deploy/compose.hostnet.yml), api on 127.0.0.1:$QUADFIELD_API_PORT, redis on 127.0.0.1:$QUADFIELD_REDIS_PORT"
else
  export QUADFIELD_BIND=127.0.0.1
  API_URL="http://127.0.0.1:8000"
  log "bridge network: the compose file as it is, api published on 127.0.0.1:8000"
fi
compose() { "${COMPOSE[@]}" -p "$PROJECT" "${COMPOSE_FILES[@]}" "$@"; }

# Under host networking a published port means nothing; Docker discards it with a warning, but
# docker-compose 1.x refuses to create such a container ("host" network_mode is incompatible with
# port_bindings), and an override file cannot remove a list entry there. So the stack runs from the merged
# configuration (`compose config` of both files, variables resolved) less the `ports` of host-networked
# services: deploy/.build/compose.hostnet.merged.yml.
merge_hostnet() {
  local merged="$BUILD/compose.hostnet.merged.yml" text
  if [ "${COMPOSE[0]}" = docker-compose ]; then text="$(compose config)"; else text="$(compose config --format json)"; fi
  printf '%s\n' "$text" | python3 -c '
import json, sys
text = sys.stdin.read()
try:
    config = json.loads(text)
except ValueError:
    import yaml  # Debian docker-compose (1.x) depends on python3-yaml
    config = yaml.safe_load(text)
for service in config["services"].values():
    if service.get("network_mode") == "host":
        service.pop("ports", None)
json.dump(config, sys.stdout, indent=2)  # JSON is YAML
' >"$merged.tmp" || die "could not merge the compose files"
  mv "$merged.tmp" "$merged"
  COMPOSE_FILES=(-f "$merged")
  log "host networking: the stack runs from deploy/.build/compose.hostnet.merged.yml (both files merged, published port dropped)"
}

# --- base images: the defaults, or stand-ins from Debian packages -----------------------------------
can_pull() { docker image inspect "$1" >/dev/null 2>&1 || timeout 120 docker pull -q "$1" >/dev/null 2>&1; }

MIRROR="${QUADFIELD_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
debian_base() {  # debian_base SUITE -> tag of a minimal Debian image made with debootstrap + docker import
  local suite="$1" tag="quadfield-standin/debian:$1"
  if [ "$REBUILD_STANDINS" = 0 ] && docker image inspect "$tag" >/dev/null 2>&1; then echo "$tag"; return; fi
  if [ "$REBUILD_STANDINS" = 1 ] || [ ! -s "$BUILD/debian-$suite.tar" ]; then
    command -v debootstrap >/dev/null || apt_install debootstrap >&2
    log "debootstrap --variant=minbase $suite ($MIRROR) into deploy/.build/rootfs-$suite" >&2
    rm -rf "$BUILD/rootfs-$suite"
    quiet "debootstrap-$suite" debootstrap --variant=minbase "$suite" "$BUILD/rootfs-$suite" "$MIRROR" >&2 \
      || die "debootstrap $suite failed"
    rm -rf "$BUILD/rootfs-$suite"/var/cache/apt/archives/*.deb "$BUILD/rootfs-$suite"/var/lib/apt/lists/*
    tar -C "$BUILD/rootfs-$suite" --numeric-owner -cf "$BUILD/debian-$suite.tar.tmp" . \
      && mv "$BUILD/debian-$suite.tar.tmp" "$BUILD/debian-$suite.tar"
    rm -rf "$BUILD/rootfs-$suite"
  fi
  log "docker import deploy/.build/debian-$suite.tar as $tag" >&2
  docker import --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["bash"]' "$BUILD/debian-$suite.tar" "$tag" >/dev/null
  echo "$tag"
}

standin() {  # standin NAME SUITE TAG -> builds deploy/standin/NAME.Dockerfile FROM a debootstrapped SUITE
  local name="$1" suite="$2" tag="$3" base ctx
  if [ "$REBUILD_STANDINS" = 0 ] && docker image inspect "$tag" >/dev/null 2>&1; then
    log "stand-in $tag exists"; return
  fi
  base="$(debian_base "$suite")"
  [ -n "$base" ] || die "no Debian $suite base image for the stand-in $tag"
  # the host's locally added CA certificates, so that a TLS-intercepting egress proxy is trusted in there too
  ctx="$BUILD/standin-ctx"; rm -rf "$ctx"; mkdir -p "$ctx/ca"
  cp /usr/local/share/ca-certificates/*.crt "$ctx/ca/" 2>/dev/null || true
  log "building stand-in $tag (deploy/standin/$name.Dockerfile FROM $base)"
  quiet "standin-$name" docker build "${BUILD_NET[@]}" --build-arg "BASE=$base" -t "$tag" \
    -f "deploy/standin/$name.Dockerfile" "$ctx" || die "stand-in $tag did not build"
}

pick_image() {  # pick_image VAR DEFAULT STANDIN_NAME SUITE STANDIN_TAG
  local var="$1" default="$2"
  if [ -n "${!var:-}" ]; then log "$var=${!var} (given)"; return; fi
  if can_pull "$default"; then export "$var=$default"; log "$var=$default (pulled)"; return; fi
  log "$default cannot be pulled: using a stand-in from Debian packages"
  standin "$3" "$4" "$5"
  export "$var=$5"
  log "$var=$5"
}
pick_image QUADFIELD_NODE_IMAGE node:20-slim node trixie quadfield-standin/node:20-slim
pick_image QUADFIELD_PYTHON_IMAGE python:3.11-slim python bookworm quadfield-standin/python:3.11-slim
pick_image QUADFIELD_REDIS_IMAGE redis:7-alpine redis bookworm quadfield-standin/redis:7

pip_find_links() {  # the find-links locations of the host's pip configuration, one a line
  python3 -m pip config list 2>/dev/null | python3 -c '
import sys
for line in sys.stdin:
    key, _, value = line.strip().partition("=")
    if key.endswith("find-links"):
        print("\n".join(value.strip("\x27\x22").split()))'
}

# --- torch: the PyTorch CPU index, or a local CPU wheel at the pinned version -------------------------
TORCH_PIN="$(sed -n 's/^torch==\([^ ;#]*\).*/\1/p' constraints.txt | head -n 1)"
[ -n "$TORCH_PIN" ] || die "constraints.txt pins no torch version"
if [ -n "${QUADFIELD_TORCH_INDEX_URL:-}" ]; then
  log "torch index given: $QUADFIELD_TORCH_INDEX_URL ${QUADFIELD_TORCH_FIND_LINKS:+(find-links $QUADFIELD_TORCH_FIND_LINKS)}"
elif curl -fsS -m 15 -o /dev/null https://download.pytorch.org/whl/cpu/torch/ 2>/dev/null; then
  log "torch $TORCH_PIN from https://download.pytorch.org/whl/cpu (the default)"
else
  [ "$QUADFIELD_SMOKE_HOSTNET" = 1 ] || die "download.pytorch.org is unreachable, and a local wheel needs the host-networked build"
  dirs=()
  [ -n "${QUADFIELD_TORCH_WHEEL_DIR:-}" ] && dirs+=("$QUADFIELD_TORCH_WHEEL_DIR")
  # shellcheck disable=SC2206
  [ -n "${PIP_FIND_LINKS:-}" ] && dirs+=($PIP_FIND_LINKS)
  while read -r d; do dirs+=("${d#file://}"); done < <(pip_find_links)
  wheel=""
  for d in "${dirs[@]}"; do
    [ -d "$d" ] || continue
    wheel="$(ls "$d"/torch-"$TORCH_PIN"+cpu-cp311-cp311-*linux*_x86_64.whl "$d"/torch-"$TORCH_PIN"-cp311-cp311-*linux*_x86_64.whl 2>/dev/null | head -n 1 || true)"
    [ -n "$wheel" ] && break
  done
  [ -n "$wheel" ] || die "download.pytorch.org is unreachable and no torch-$TORCH_PIN cp311 wheel is in ${dirs[*]:-the pip find-links}"
  mkdir -p "$BUILD/wheels"; rm -f "$BUILD/wheels"/*.whl
  ln -s "$wheel" "$BUILD/wheels/"
  # a fixed port where it is free: the URL is a build argument, and a new one would redo the cached torch layer
  port="${QUADFIELD_WHEEL_PORT:-38471}"
  if curl -s -m 2 -o /dev/null "http://127.0.0.1:$port/" 2>/dev/null; then port="$(free_port)"; fi
  python3 -m http.server --bind 127.0.0.1 --directory "$BUILD/wheels" "$port" >"$BUILD/wheel-server.log" 2>&1 &
  HTTP_PID=$!
  for _ in $(seq 20); do curl -fsS -m 2 -o /dev/null "http://127.0.0.1:$port/" 2>/dev/null && break; sleep 0.5; done
  export QUADFIELD_TORCH_INDEX_URL=https://pypi.org/simple QUADFIELD_TORCH_FIND_LINKS="http://127.0.0.1:$port/"
  log "download.pytorch.org is unreachable: torch from $wheel, served at $QUADFIELD_TORCH_FIND_LINKS; its dependencies from PyPI"
fi

# --- the image, built once (only `api` has a build section; `worker` runs the same tag) --------------
export QUADFIELD_IMAGE="${QUADFIELD_IMAGE:-quadfield:local}"
log "compose config: services $(compose config --services | tr '\n' ' ')"
[ "$QUADFIELD_SMOKE_HOSTNET" = 1 ] && merge_hostnet
log "building $QUADFIELD_IMAGE once: compose build api (NODE_IMAGE=$QUADFIELD_NODE_IMAGE PYTHON_IMAGE=$QUADFIELD_PYTHON_IMAGE TORCH_INDEX_URL=${QUADFIELD_TORCH_INDEX_URL:-default} TORCH_FIND_LINKS=${QUADFIELD_TORCH_FIND_LINKS:-})"
B0=$(date +%s)
quiet build compose build api || die "the image did not build"
log "image built in $(( $(date +%s) - B0 )) s: $(docker image inspect -f '{{.Id}} {{.Size}} bytes' "$QUADFIELD_IMAGE")"
grep -E '^torch [0-9]|Successfully (built|tagged)' "$BUILD/build.log" | sed 's/^/    | /' || true
docker run --rm "${BUILD_NET[@]}" "$QUADFIELD_IMAGE" python -c \
  "import torch, service, core; print('in the image: torch', torch.__version__, '| user', __import__('getpass').getuser())" \
  | sed 's/^/    | /'

# --- the stack, and the smoke test ----------------------------------------------------------------
log "compose up -d --no-build (redis, api, worker)"
STACK_UP=1
quiet compose-up compose up -d --no-build || die "the stack did not come up"
compose ps | sed 's/^/    | /'
running() { [ "$(docker inspect -f '{{.State.Running}}' "$(compose ps -q "$1")" 2>/dev/null)" = true ]; }
for _ in $(seq 180); do
  curl -fsS -m 3 -o /dev/null "$API_URL/healthz" 2>/dev/null && break
  running api && running worker || break
  sleep 1
done
curl -fsS -m 3 -o /dev/null "$API_URL/healthz" || { compose logs --no-color --tail 40 | sed 's/^/    | /'; die "the API did not answer on $API_URL/healthz"; }
log "the API answers on $API_URL"
# the worker must be connected to Redis before the job can run; wait for Celery's "ready"
for _ in $(seq 120); do
  compose logs --no-color worker 2>/dev/null | grep -q 'ready\.' && break
  sleep 1
done
compose logs --no-color worker 2>/dev/null | grep -E 'Connected to|ready\.' | sed 's/^/    | /' || true

log "smoke test: deploy/smoke_client.py $API_URL"
if ! python3 deploy/smoke_client.py "$API_URL" --timeout "${QUADFIELD_SMOKE_TIMEOUT:-300}"; then
  compose logs --no-color --tail 60 | sed 's/^/    | /'
  die "the smoke test failed"
fi
compose logs --no-color worker 2>/dev/null | grep -E 'Task quadfield.run_job' | cut -c 1-160 | sed 's/^/    | /' || true
