"""Deployment files: the compose files validate (where a compose client exists), the Dockerfile is sane, and
(slow, opt-in) deploy/smoke.sh builds the image, brings the stack up and pushes a job through it."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HOSTNET = REPO / "deploy" / "compose.hostnet.yml"
SMOKE = REPO / "deploy" / "smoke.sh"


def _compose_command() -> list[str] | None:
    """`docker compose` (the v2 plugin) or Debian's `docker-compose`, whichever is installed."""
    if shutil.which("docker") is not None:
        if subprocess.run(["docker", "compose", "version"], capture_output=True, timeout=30).returncode == 0:
            return ["docker", "compose"]
    if shutil.which("docker-compose") is not None:
        return ["docker-compose"]
    return None


COMPOSE = _compose_command()
needs_compose = pytest.mark.skipif(COMPOSE is None, reason="neither `docker compose` nor `docker-compose` is installed")


def _config(*files: Path, args: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    cmd = [*COMPOSE, *[a for f in files for a in ("-f", str(f))], "config", *args]
    env = {k: v for k, v in os.environ.items() if not k.startswith("QUADFIELD_")}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=REPO, env=env)


@needs_compose
def test_docker_compose_config_validates():
    r = _config(REPO / "docker-compose.yml", args=("--services",))
    assert r.returncode == 0, r.stderr
    assert set(r.stdout.split()) == {"api", "worker", "redis"}


@needs_compose
def test_hostnet_override_validates():
    import yaml

    r = _config(REPO / "docker-compose.yml", HOSTNET)
    assert r.returncode == 0, r.stderr
    services = yaml.safe_load(r.stdout)["services"]
    assert {s["network_mode"] for s in services.values()} == {"host"}
    assert services["api"]["build"]["network"] == "host"
    assert services["api"]["environment"]["QUADFIELD_REDIS_URL"].startswith("redis://127.0.0.1:")
    assert services["api"]["command"][services["api"]["command"].index("--host") + 1] == "127.0.0.1"


def _compose() -> dict:
    import yaml

    return yaml.safe_load((REPO / "docker-compose.yml").read_text())


def test_compose_worker_is_scalable():
    compose = _compose()
    worker = compose["services"]["worker"]
    # --scale worker=N needs no fixed container name and no published port
    assert "container_name" not in worker and "ports" not in worker
    assert worker["command"][:2] == ["quadfield", "worker"]
    assert compose["services"]["api"]["environment"]["QUADFIELD_REDIS_URL"] == worker["environment"]["QUADFIELD_REDIS_URL"]


def test_compose_builds_the_image_once_and_publishes_on_loopback():
    services = _compose()["services"]
    assert "build" in services["api"] and "build" not in services["worker"]
    assert services["api"]["image"] == services["worker"]["image"]
    assert "quadfield:local" in services["api"]["image"]
    assert services["api"]["ports"] == ["${QUADFIELD_BIND:-127.0.0.1}:8000:8000"]
    assert "network_mode" not in services["api"]  # host networking only in deploy/compose.hostnet.yml
    args = services["api"]["build"]["args"]
    assert args["NODE_IMAGE"].endswith(":-node:20-slim}") and args["PYTHON_IMAGE"].endswith(":-python:3.11-slim}")
    assert services["redis"]["image"] == "${QUADFIELD_REDIS_IMAGE:-redis:7-alpine}"


def test_dockerfile_runs_as_non_root_with_cpu_torch_and_checkpoint():
    text = (REPO / "Dockerfile").read_text()
    # the base images are build arguments, declared before the first FROM, defaults unchanged
    assert re.search(r"^ARG PYTHON_IMAGE=python:3\.\d+-slim$", text, re.M)
    assert re.search(r"^ARG NODE_IMAGE=node:20-slim$", text, re.M)
    assert text.index("ARG PYTHON_IMAGE") < text.index("\nFROM ")
    assert re.search(r"^FROM \$\{NODE_IMAGE\} AS viewer$", text, re.M)
    assert re.search(r"^FROM \$\{PYTHON_IMAGE\}$", text, re.M)
    assert re.search(r"^USER (?!root)\w+", text, re.M)
    assert "ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu" in text and "-c constraints.txt" in text
    assert "QUADFIELD_CHECKPOINT=/app/models/default.pt" in text and "COPY models/" in text


def test_dockerignore_keeps_the_smoke_build_out_of_the_context():
    lines = (REPO / ".dockerignore").read_text().split()
    assert "deploy/.build" in lines and ".venv" in lines and ".git" in lines


def _deploy_skip_reason() -> str | None:
    if os.environ.get("QUADFIELD_DEPLOY_TEST") == "0":
        return "QUADFIELD_DEPLOY_TEST=0 turns the deploy smoke test off"
    if os.uname().sysname != "Linux":
        return "Docker needs Linux"
    if shutil.which("python3") is None or shutil.which("curl") is None or shutil.which("git") is None:
        return "deploy/smoke.sh needs python3, curl and git on the host"
    docker_answers = shutil.which("docker") is not None and subprocess.run(
        ["docker", "info"], capture_output=True, timeout=30).returncode == 0
    if docker_answers:
        return None
    if os.geteuid() != 0:
        return "no Docker daemon answers and this is not root, so deploy/smoke.sh cannot start one"
    if shutil.which("dockerd") is None and shutil.which("apt-get") is None:
        return "no dockerd, and no apt-get to install Debian's docker.io"
    return None


SKIP_REASON = _deploy_skip_reason()


@pytest.mark.slow
@pytest.mark.timeout(2400)
@pytest.mark.skipif(SKIP_REASON is not None, reason=SKIP_REASON or "")
def test_smoke_script_builds_runs_and_quadrangulates_through_a_worker():
    """deploy/smoke.sh end to end: about 5.5 min from nothing on 2 cores (stand-in base images from Debian,
    torch from the local wheel, npm ci, pip), about 1 min once the images are cached; QUADFIELD_DEPLOY_TEST=0
    skips it. The script exits 3 where Docker cannot be had (dockerd does not start, apt-get fails): a skip."""
    r = subprocess.run(["bash", str(SMOKE)], capture_output=True, text=True, timeout=2300, cwd=REPO)
    out = r.stdout + r.stderr
    if r.returncode == 3:
        pytest.skip("deploy/smoke.sh: " + next((ln for ln in reversed(out.splitlines()) if "UNAVAILABLE" in ln), out[-300:]))
    assert r.returncode == 0, out[-6000:]
    assert "SMOKE TEST PASSED" in out
    assert re.search(r"OK: the job went through Redis to a Celery worker.* came back as \d+ quads", out), out[-3000:]
