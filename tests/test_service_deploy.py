"""Deployment files: the compose file validates (where docker compose exists), the Dockerfile is sane."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _compose_available() -> bool:
    if shutil.which("docker") is None:
        return False
    return subprocess.run(["docker", "compose", "version"], capture_output=True, timeout=30).returncode == 0


@pytest.mark.skipif(not _compose_available(), reason="the docker client with the compose plugin is not installed")
def test_docker_compose_config_validates():
    r = subprocess.run(["docker", "compose", "-f", str(REPO / "docker-compose.yml"), "config", "--services"],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 0, r.stderr
    assert set(r.stdout.split()) == {"api", "worker", "redis"}


def test_compose_worker_is_scalable():
    import yaml

    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    worker = compose["services"]["worker"]
    # --scale worker=N needs no fixed container name and no published port
    assert "container_name" not in worker and "ports" not in worker
    assert worker["command"][:2] == ["quadfield", "worker"]
    assert compose["services"]["api"]["environment"]["QUADFIELD_REDIS_URL"] == worker["environment"]["QUADFIELD_REDIS_URL"]


def test_dockerfile_runs_as_non_root_with_cpu_torch_and_checkpoint():
    text = (REPO / "Dockerfile").read_text()
    assert re.search(r"^FROM python:3\.\d+-slim", text, re.M)
    assert re.search(r"^USER (?!root)\w+", text, re.M)
    assert "download.pytorch.org/whl/cpu" in text and "-c constraints.txt" in text
    assert "QUADFIELD_CHECKPOINT=/app/models/default.pt" in text and "COPY models/" in text
