"""A real ``quadfield serve`` process on 127.0.0.1 (random free port) for end-to-end tests."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
#: the console script installed with the package (``python -m core.cli`` would import core.cli twice)
QUADFIELD = [str(Path(sys.executable).with_name("quadfield"))]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def service_env(data_dir: Path, **extra: str) -> dict:
    env = dict(os.environ)
    env.update({
        "QUADFIELD_DATA_DIR": str(data_dir),
        "QUADFIELD_CHECKPOINT": str(data_dir / "no-checkpoint.pt"),
        "QUADFIELD_WORKERS": "2",
        "QUADFIELD_EXPOSE_WORKER": "true",  # the crash tests kill the worker by its PID
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": str(REPO),
    })
    env.update(extra)
    return env


def wait_until(check, timeout: float, what: str, proc: subprocess.Popen | None = None, log: Path | None = None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: process exited with {proc.returncode}: {log.read_text()[-3000:] if log else ''}")
        try:
            if check():
                return
        except Exception:  # not up yet (connection refused, partial start)
            pass
        time.sleep(0.1)
    raise AssertionError(f"{what} not ready within {timeout} s: {log.read_text()[-3000:] if log else ''}")


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextmanager
def live_server(data_dir: Path, **env: str):
    """Start ``python -m core.cli serve``; yields (base_url, process)."""
    data_dir.mkdir(parents=True, exist_ok=True)
    port = free_port()
    log = data_dir / "server.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            [*QUADFIELD, "serve", "--host", "127.0.0.1", "--port", str(port)],
            cwd=REPO, env=service_env(data_dir, **env), stdout=out, stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until(lambda: httpx.get(url + "/healthz", timeout=2).status_code == 200, 90, "quadfield serve", proc, log)
        yield url, proc
    finally:
        stop(proc)
