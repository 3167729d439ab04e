"""A real ``quadfield serve --workers 2`` on 127.0.0.1 for the service benchmarks.

Its own free port, data folder and log; the caller's environment without QUADFIELD_* (so the
defaults apply) plus the benchmark's settings; started, waited for and always stopped.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
#: the console script next to this interpreter, so the server's PID is the API process itself
QUADFIELD = Path(sys.executable).with_name("quadfield")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Server:
    """The server process: ``env`` is added to its environment; it counts as up once ``ready_path`` answers 200."""

    root: Path
    env: dict[str, str] = field(default_factory=dict)
    ready_path: str = "/healthz"
    start_timeout_s: float = 120.0
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen | None = None

    @property
    def data_dir(self) -> Path:
        return self.root / "data"

    @property
    def log_path(self) -> Path:
        return self.root / "server.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def environment(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("QUADFIELD_")}
        env.update({"QUADFIELD_DATA_DIR": str(self.data_dir), "PYTHONPATH": str(REPO)})
        env.update(self.env)
        return env

    def start(self) -> None:
        """Start the process (log appended, so a restart keeps the earlier output) and wait until it is ready."""
        self.data_dir.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen(
                [str(QUADFIELD), "serve", "--host", "127.0.0.1", "--port", str(self.port), "--workers", "2"],
                cwd=REPO, env=self.environment(), stdout=log, stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"quadfield serve exited with {self.proc.returncode}: {self.log()[-2000:]}")
            try:
                if httpx.get(self.url + self.ready_path, timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"quadfield serve did not answer {self.ready_path} within {self.start_timeout_s:g} s: {self.log()[-2000:]}")

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self, timeout: float = 20.0) -> None:
        """SIGTERM, then SIGKILL after ``timeout``; a no-op when the process has already ended."""
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@contextmanager
def running(server: Server) -> Iterator[Server]:
    """Start ``server`` and stop it when the block ends, however it ends."""
    try:
        server.start()
        yield server
    finally:
        server.stop()
