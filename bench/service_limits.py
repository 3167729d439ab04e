"""Check the service's limits against a real ``quadfield serve --workers 2`` on 127.0.0.1.

    .venv/bin/python bench/service_limits.py [--body out/body_T.obj]

Starts its own servers (random free port, fresh QUADFIELD_DATA_DIR and TMPDIR each, every
QUADFIELD_* variable of the caller dropped so the defaults apply), measures six rows (a 60 MiB
face bomb, a 1 GiB chunked upload, 40 concurrent synchronous requests under a /healthz probe, the
quality report of the MakeHuman body, API keys, graceful shutdown) and prints a markdown table
with the measured values and pass/fail per row, then ``N passed, M failed``. It always exits 0:
the table is the result. Every server it started is stopped, on errors too.
"""
from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import httpx
from live_service import REPO, Server, running

COMMAND = ".venv/bin/python bench/service_limits.py"
DEFAULT_BODY = REPO / "out" / "body_T.obj"
MIB = 1 << 20
#: the service's default QUADFIELD_MAX_UPLOAD_BYTES; the body limit adds 64 KiB of multipart framing
MAX_UPLOAD_BYTES = 64 * MIB
BODY_LIMIT = MAX_UPLOAD_BYTES + 64 * 1024
SAMPLE_PERIOD_S = 0.02
START_TIMEOUT_S = 90.0
#: a tetrahedron: the first synchronous request waits for the forkserver's warm-up, so later timings do not
TETRAHEDRON = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"


@dataclass
class Row:
    """One line of the results table."""

    check: str
    request: str
    measured: str
    goal: str
    passed: bool


# --------------------------------------------------------------------------- the server process


class LimitsServer(Server):
    """A server on method=curvature only (no checkpoint: it starts faster), one thread per job, and its own
    TMPDIR, where starlette spools multipart uploads (measured in row 2)."""

    def __init__(self, root: Path, env: dict[str, str] | None = None):
        super().__init__(root, {"QUADFIELD_CHECKPOINT": str(root / "data" / "no-checkpoint.pt"), "TMPDIR": str(root / "tmp"),
                                "OMP_NUM_THREADS": "1", **(env or {})}, start_timeout_s=START_TIMEOUT_S)

    @property
    def tmp_dir(self) -> Path:
        return self.root / "tmp"

    def start(self) -> None:
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        super().start()

    def warm_up(self, headers: dict[str, str] | None = None) -> None:
        """One tiny synchronous request: it waits for the forkserver's preload, which would skew the first row."""
        httpx.post(self.url + "/v1/quadmesh?method=curvature", files={"file": ("tet.obj", TETRAHEDRON)},
                   headers=headers or {}, timeout=120)


# --------------------------------------------------------------------------- measuring the server


def vm_rss_bytes(pid: int) -> int:
    """The process's resident set size from /proc/PID/status (0 once it has gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except FileNotFoundError:
        pass
    return 0


def open_file_bytes(pid: int, dirs: tuple[Path, ...]) -> int:
    """Bytes in the files under ``dirs`` that the process holds open, deleted ones included.

    Python's temporary files are unlinked at once (or made with O_TMPFILE), so ``du`` never sees
    a multipart spool while it is written; its open descriptor does.
    """
    prefixes = tuple(str(d) for d in dirs)
    total = 0
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except FileNotFoundError:
        return 0
    for fd in fds:
        try:
            if os.readlink(f"/proc/{pid}/fd/{fd}").startswith(prefixes):
                total += os.stat(f"/proc/{pid}/fd/{fd}").st_size
        except OSError:  # closed between listdir and stat
            pass
    return total


class Sampler(threading.Thread):
    """Samples a process's RSS and its open spool files every 20 ms while a request runs; keeps the peaks."""

    def __init__(self, pid: int, spool_dirs: tuple[Path, ...] = ()):
        super().__init__(name="sampler", daemon=True)
        self.pid, self.spool_dirs = pid, spool_dirs
        self.rss_before = vm_rss_bytes(pid)
        self.rss_peak = self.rss_before
        self.spool_peak = 0
        self._done = threading.Event()

    def run(self) -> None:
        while not self._done.wait(SAMPLE_PERIOD_S):
            self.rss_peak = max(self.rss_peak, vm_rss_bytes(self.pid))
            if self.spool_dirs:
                self.spool_peak = max(self.spool_peak, open_file_bytes(self.pid, self.spool_dirs))

    def __enter__(self) -> Sampler:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self._done.set()
        self.join()

    @property
    def rss_growth(self) -> int:
        return self.rss_peak - self.rss_before


def du_bytes(path: Path) -> int:
    """Bytes of the files under ``path`` (what a directory listing can see)."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def mb(n: float) -> str:
    return f"{n / 1e6:.1f} MB"


def error_code(response: httpx.Response) -> str:
    """The ``error`` of a JSON error body, else an empty string."""
    try:
        return str(response.json().get("error", ""))
    except ValueError:
        return ""


def percentile(values: list[float], q: float) -> float:
    """The nearest-rank ``q`` percentile (0 < q <= 100) of a non-empty list."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(q / 100 * len(ordered)) - 1)]


# --------------------------------------------------------------------------- row 1: face bomb


def face_bomb(size: int) -> bytes:
    """An OBJ of ``size`` bytes: 3 vertices and then only ``f 1 2 3`` lines (millions of faces)."""
    head = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"
    return head + b"f 1 2 3\n" * ((size - len(head)) // 8)


def post_bomb(url: str, body: bytes) -> tuple[int, str, float]:
    """POST the bomb to /v1/jobs?method=curvature; (status, error code, seconds)."""
    started = time.perf_counter()
    r = httpx.post(url + "/v1/jobs?method=curvature", files={"file": ("bomb.obj", body)}, timeout=60)
    return r.status_code, error_code(r), time.perf_counter() - started


def bomb_check(parallel: int) -> str:
    """The table's name of the face-bomb row with ``parallel`` requests."""
    return f"1. 60 MiB face bomb ×{parallel}" + (" (concurrent)" if parallel > 1 else "")


def row_face_bomb(server: Server, parallel: int) -> Row:
    """``parallel`` 60 MiB face bombs at once: each must be a quick 413 too_many_faces, the API's RSS flat."""
    body = face_bomb(60 * MIB)
    with Sampler(server.pid) as sampler, ThreadPoolExecutor(parallel) as pool:
        results = list(pool.map(lambda _: post_bomb(server.url, body), range(parallel)))
    answers = ", ".join(sorted({f"{status} {code}" for status, code, _ in results}))
    slowest = max(seconds for _, _, seconds in results)
    ok = all(status == 413 and code == "too_many_faces" for status, code, _ in results)
    return Row(
        check=bomb_check(parallel),
        request=f"POST /v1/jobs?method=curvature, OBJ of 3 vertices + {(len(body) - 24) // 8:,} `f 1 2 3`",
        measured=f"{answers}; wall {slowest:.2f} s; API RSS +{mb(sampler.rss_growth)} (peak − before)",
        goal="413 too_many_faces, < 2 s, RSS growth < 200 MB",
        passed=ok and slowest < 2.0 and sampler.rss_growth < 200e6,
    )


# --------------------------------------------------------------------------- row 2: chunked gigabyte


@dataclass
class ChunkedResult:
    """What happened to one chunked upload: the answer, how much went out, and how it ended."""

    status: int | None
    error: str
    body_bytes_sent: int
    seconds: float
    ending: str


def chunk(data: bytes) -> bytes:
    """One HTTP/1.1 chunk of Transfer-Encoding: chunked."""
    return f"{len(data):x}\r\n".encode() + data + b"\r\n"


def multipart_chunks(total: int, piece: int = MIB) -> Iterator[bytes]:
    """A multipart body whose ``file`` part is ``total`` zero bytes, as chunks, then the last chunk."""
    boundary = "quadfieldbench"
    yield chunk(f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="zeros.obj"\r\n'
                "Content-Type: application/octet-stream\r\n\r\n".encode())
    zeros = bytes(piece)
    for _ in range(total // piece):
        yield chunk(zeros)
    yield chunk(f"\r\n--{boundary}--\r\n".encode())
    yield b"0\r\n\r\n"


def status_of_response(raw: bytes) -> tuple[int | None, str]:
    """(status, error code) from the raw bytes of an HTTP response (its JSON body may be cut)."""
    if not raw.startswith(b"HTTP/"):
        return None, ""
    status = int(raw.split(b" ", 2)[1])
    marker = b'"error": "'
    at = raw.find(marker)
    code = raw[at + len(marker):].split(b'"', 1)[0].decode() if at >= 0 else ""
    return status, code


def chunked_upload(port: int, path: str, total: int, timeout_s: float) -> ChunkedResult:
    """Stream a chunked multipart body of ``total`` zeros over a raw socket until the server answers or closes.

    The socket is non-blocking and polled with select, so the count of bytes sent is what the
    kernel took before the answer (socket buffers included), and the loop ends at ``timeout_s``.
    """
    head = (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: multipart/form-data; boundary=quadfieldbench\r\n"
            "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n").encode()
    chunks = multipart_chunks(total)
    sent, received, ending = 0, b"", "timeout"
    started = time.perf_counter()
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(head)
        sock.setblocking(False)
        pending = next(chunks)
        while time.perf_counter() - started < timeout_s:
            readable, writable, _ = select.select([sock], [sock] if pending else [], [], 0.2)
            if readable:
                received, ending = read_answer(sock, started + timeout_s), "answered"
                break
            if writable:
                try:
                    n = sock.send(pending)
                except (BrokenPipeError, ConnectionResetError):
                    ending = "closed while sending"
                    break
                sent += n
                pending = pending[n:] or next(chunks, b"")
    status, code = status_of_response(received)
    return ChunkedResult(status, code, sent, time.perf_counter() - started, ending)


def read_answer(sock: socket.socket, deadline: float) -> bytes:
    """Whatever the server sends until it closes (or a reset, or ``deadline``)."""
    data = b""
    while time.perf_counter() < deadline:
        select.select([sock], [], [], 0.2)
        try:
            piece = sock.recv(65536)
        except BlockingIOError:
            continue
        except ConnectionResetError:
            break
        if not piece:
            break
        data += piece
    return data


def row_chunked_gigabyte(server: Server) -> Row:
    """1 GiB chunked (no Content-Length) to /v1/quadmesh: a 413 within 2 s, little sent, little spooled, nothing left."""
    dirs = (server.tmp_dir, server.data_dir)
    before = sum(du_bytes(d) for d in dirs)
    with Sampler(server.pid, spool_dirs=dirs) as sampler:
        result = chunked_upload(server.port, "/v1/quadmesh?method=curvature", 1 << 30, timeout_s=30)
    time.sleep(0.5)  # let the request's clean-up run before looking at the dirs
    left = sum(du_bytes(d) for d in dirs) - before
    budget = 1.25 * BODY_LIMIT
    return Row(
        check="2. 1 GiB chunked upload",
        request="POST /v1/quadmesh, Transfer-Encoding: chunked, multipart file part of zeros (raw socket)",
        measured=(f"{result.status} {result.error} ({result.ending}) after {result.seconds:.2f} s; client sent "
                  f"{mb(result.body_bytes_sent)} (limit {mb(BODY_LIMIT)}); spool peak {mb(sampler.spool_peak)}, "
                  f"left in TMPDIR + data dir {mb(left)}; API RSS +{mb(sampler.rss_growth)}"),
        goal="413 < 2 s; sent and spooled ≤ 1.25 × limit; nothing left",
        passed=(result.status == 413 and result.seconds < 2.0 and result.body_bytes_sent <= budget
                and sampler.spool_peak <= budget and left < MIB),
    )


# --------------------------------------------------------------------------- row 3: synchronous flood


def probe_healthz(url: str, stop, probes) -> None:
    """GET /healthz every 50 ms until ``stop``, appending (seconds since the first probe, latency); a failure counts as 10 s.

    Runs in a process of its own (see row_sync_flood): in the process that uploads the bodies, the uploading
    threads would hold the probe back, and their wait would be counted as the server's.
    """
    first = time.perf_counter()
    with httpx.Client(timeout=10) as client:
        while not stop.wait(0.05):
            started = time.perf_counter()
            try:
                ok = client.get(url + "/healthz").status_code == 200
            except httpx.TransportError:
                ok = False
            probes.append((started - first, time.perf_counter() - started if ok else 10.0))


def post_sync(url: str, body: bytes, query: str, barrier: threading.Barrier) -> httpx.Response | None:
    """POST /v1/quadmesh once every caller is ready (so they arrive together); None on a transport error.

    The uploading thread runs at niceness 10 (Linux sets it per thread): real clients would upload from other
    machines, and here they must not take the server's share of the two cores.
    """
    os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
    barrier.wait()
    try:
        return httpx.post(f"{url}/v1/quadmesh?{query}", files={"file": ("body.obj", body)}, timeout=180)
    except httpx.TransportError:
        return None


def row_sync_flood(server: Server, body: bytes, count: int = 40) -> Row:
    """``count`` synchronous requests at once under a /healthz probe: the probe stays fast, the excess gets 503."""
    spawn = multiprocessing.get_context("spawn")
    manager = spawn.Manager()
    probes, stop = manager.list(), manager.Event()
    probe = spawn.Process(target=probe_healthz, args=(server.url, stop, probes), daemon=True)
    probe.start()
    while not probes and probe.is_alive():  # the prober is up before the flood starts
        time.sleep(0.05)
    barrier = threading.Barrier(count)
    started = time.perf_counter()
    try:
        with ThreadPoolExecutor(count) as pool:
            responses = list(pool.map(lambda _: post_sync(server.url, body, "method=curvature", barrier), range(count)))
    finally:
        stop.set()
        probe.join(30)
        probes = list(probes)
        manager.shutdown()
    seconds = time.perf_counter() - started
    statuses = [r.status_code if r is not None else "transport error" for r in responses]
    ok200 = statuses.count(200)
    busy = [r for r in responses if r is not None and r.status_code == 503]
    with_retry = sum(1 for r in busy if "retry-after" in r.headers)
    others = sorted({f"{s} {error_code(r) if r is not None else ''}".strip() for s, r in zip(statuses, responses) if s not in (200, 503)})
    worst_at, worst = max(probes, key=lambda p: p[1])
    p99 = percentile([latency for _, latency in probes], 99)
    faces = body.count(b"\nf ")
    return Row(
        check=f"3. {count} concurrent synchronous requests",
        request=f"{count}× POST /v1/quadmesh?method=curvature ({faces} faces) + GET /healthz every 50 ms",
        measured=(f"/healthz max {worst * 1e3:.0f} ms (at +{worst_at:.1f} s), p99 {p99 * 1e3:.0f} ms ({len(probes)} probes); "
                  f"{ok200}× 200, {len(busy)}× 503 ({with_retry} with Retry-After)"
                  + (f", others: {', '.join(others)}" if others else "") + f"; all done in {seconds:.1f} s"),
        goal="/healthz max < 100 ms; only 200 or 503 + Retry-After; ≤ 6 admitted",
        passed=worst < 0.1 and not others and with_retry == len(busy) and 1 <= ok200 <= 6,
    )


# --------------------------------------------------------------------------- row 4: quality of the body


def wait_job(url: str, job_id: str, timeout_s: float, until: Callable[[dict], bool], headers: dict[str, str] | None = None) -> dict:
    """Poll GET /v1/jobs/{id} every 0.1 s until ``until(document)`` or ``timeout_s``; the last document."""
    deadline = time.monotonic() + timeout_s
    while True:
        doc = httpx.get(f"{url}/v1/jobs/{job_id}", headers=headers or {}, timeout=10).json()
        if until(doc) or time.monotonic() > deadline:
            return doc
        time.sleep(0.1)


def finished(doc: dict) -> bool:
    return doc.get("status") in ("succeeded", "failed")


def submit_job(url: str, body: bytes, query: str) -> str:
    """POST /v1/jobs and return the new job's id."""
    r = httpx.post(f"{url}/v1/jobs?{query}", files={"file": ("body.obj", body)}, timeout=60)
    r.raise_for_status()
    return r.json()["id"]


def fragment_report(checks: dict) -> dict | None:
    """The fragment report (input/output components, fragments removed) of the quadrangulator's checks.

    It is ``checks.fragments``; before commit fde4b3f it was meant to be ``checks.components``, where
    the topology count overwrote it.
    """
    return next((checks[k] for k in ("fragments", "components") if isinstance(checks.get(k), dict)), None)


def row_body_quality(server: Server, body: bytes) -> Row:
    """The body at target_faces=4000: the summary headers, and one component in the job's quality report."""
    query = "method=curvature&target_faces=4000"
    r = httpx.post(f"{server.url}/v1/quadmesh?{query}", files={"file": ("body.obj", body)}, timeout=120)
    summary = {k: v for k, v in r.headers.items() if k.lower().startswith("x-quadfield-")}
    doc = wait_job(server.url, submit_job(server.url, body, query), 180, finished)
    components = ((doc.get("quality") or {}).get("topology") or {}).get("components")
    checks = (((doc.get("report") or {}).get("quadrangulation") or {}).get("checks") or {})
    fragments = fragment_report(checks)
    removed = fragments.get("fragments_removed") if fragments else None
    return Row(
        check="4. quality of the body",
        request=f"POST /v1/quadmesh?{query}, then POST /v1/jobs?{query} + GET /v1/jobs/{{id}}",
        measured=(f"sync {r.status_code}, {', '.join(f'{k}: {v}' for k, v in summary.items())}; job {doc.get('status')}, "
                  f"quality.topology.components = {components}, report.quadrangulation.checks.components = "
                  f"{checks.get('components')!r}, fragments: {fragments if fragments else 'not in the report'}"),
        goal="200 with the X-Quadfield-* headers; components = 1; fragments removed reported",
        passed=(r.status_code == 200 and len(summary) == 3 and doc.get("status") == "succeeded" and components == 1
                and removed is not None),
    )


# --------------------------------------------------------------------------- row 5: API keys


def row_api_keys(root: Path) -> Row:
    """A server with QUADFIELD_API_KEYS=k1: /v1/model needs the key, /healthz does not."""
    with running(LimitsServer(root, {"QUADFIELD_API_KEYS": "k1"})) as server:
        bare = httpx.get(server.url + "/v1/model", timeout=10).status_code
        keyed = httpx.get(server.url + "/v1/model", headers={"Authorization": "Bearer k1"}, timeout=10).status_code
        health = httpx.get(server.url + "/healthz", timeout=10).status_code
    return Row(
        check="5. API keys",
        request="QUADFIELD_API_KEYS=k1: GET /v1/model without and with `Authorization: Bearer k1`, GET /healthz",
        measured=f"/v1/model without key {bare}, with key {keyed}; /healthz without key {health}",
        goal="401, 200; 200",
        passed=(bare, keyed, health) == (401, 200, 200),
    )


# --------------------------------------------------------------------------- row 6: graceful shutdown


def sigterm_exit_seconds(server: Server, timeout_s: float) -> float | None:
    """Send SIGTERM and time the exit; None (and a kill) when it outlives ``timeout_s``."""
    started = time.perf_counter()
    server.proc.send_signal(signal.SIGTERM)
    try:
        server.proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        server.proc.kill()
        server.proc.wait()
        return None
    return time.perf_counter() - started


def acceptable_end(doc: dict) -> bool:
    """Succeeded, or failed as interrupted with a reason."""
    error = doc.get("error") or {}
    return doc.get("status") == "succeeded" or (doc.get("status") == "failed" and error.get("code") == "interrupted"
                                                 and bool(error.get("detail")))


def describe_end(doc: dict) -> str:
    error = doc.get("error") or {}
    return doc.get("status", "?") + (f" {error.get('code')} ({error.get('detail')!r})" if error else "")


def row_graceful_shutdown(root: Path, body: bytes, grace_s: float = 5.0) -> Row:
    """Two jobs, SIGTERM while one runs, restart on the same data dir: a quick clean exit, jobs ended with a reason."""
    server = LimitsServer(root, {"QUADFIELD_SHUTDOWN_GRACE_S": f"{grace_s:g}"})
    with running(server):
        server.warm_up()
        ids = [submit_job(server.url, body, "method=curvature") for _ in range(2)]
        running_doc = wait_job(server.url, ids[0], 60, lambda d: d.get("status") != "queued")
        exit_s = sigterm_exit_seconds(server, timeout_s=4 * grace_s + 10)
        exit_code = server.proc.returncode
    log = server.log()
    dirty = [word for word in ("Traceback", "BrokenPipeError") if word in log]
    with running(LimitsServer(root, {"QUADFIELD_SHUTDOWN_GRACE_S": f"{grace_s:g}"})) as again:
        ends = [httpx.get(f"{again.url}/v1/jobs/{job_id}", timeout=10).json() for job_id in ids]
    exit_text = f"{exit_s:.1f} s" if exit_s is not None else f"not within {4 * grace_s + 10:g} s (killed)"
    return Row(
        check="6. graceful shutdown",
        request=f"QUADFIELD_SHUTDOWN_GRACE_S={grace_s:g}: 2 jobs, SIGTERM while the first is {running_doc.get('status')}, restart",
        measured=(f"exit after {exit_text} (status {exit_code}); log: {', '.join(dirty) or 'no Traceback/BrokenPipeError'}; "
                  f"after restart: {'; '.join(describe_end(d) for d in ends)}"),
        goal="exit ≤ grace + 5 s; clean log; succeeded or interrupted with a reason",
        passed=exit_s is not None and exit_s <= grace_s + 5 and not dirty and all(acceptable_end(d) for d in ends),
    )


# --------------------------------------------------------------------------- the table


def table(rows: list[Row]) -> str:
    """The rows as a markdown table."""
    lines = ["| Check | Request | Measured | Goal | Result |", "|---|---|---|---|---|"]
    lines += [f"| {r.check} | {r.request} | {r.measured} | {r.goal} | {'pass' if r.passed else '**FAIL**'} |" for r in rows]
    return "\n".join(lines)


def guarded(name: str, measure: Callable[[], Row]) -> Row:
    """Run one row's measurement; an exception becomes a failed row instead of ending the run."""
    try:
        return measure()
    except Exception as exc:  # the table must still print: a crash of one check is that check's result
        return Row(check=name, request="", measured=f"error: {type(exc).__name__}: {str(exc)[:300]}", goal="", passed=False)


def load_text() -> str:
    """The 1-minute load average and the CPU count, so a reader can judge the timings."""
    return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"


def measure_all(root: Path, body: bytes) -> list[Row]:
    """Rows 1–4 on one server, then the key server (5) and the shutdown server (6)."""
    rows: list[Row] = []
    with running(LimitsServer(root / "main")) as server:
        server.warm_up()
        rows.append(guarded(bomb_check(1), lambda: row_face_bomb(server, 1)))
        rows.append(guarded(bomb_check(3), lambda: row_face_bomb(server, 3)))
        rows.append(guarded("2. 1 GiB chunked upload", lambda: row_chunked_gigabyte(server)))
        rows.append(guarded("3. 40 concurrent synchronous requests", lambda: row_sync_flood(server, body)))
        rows.append(guarded("4. quality of the body", lambda: row_body_quality(server, body)))
    rows.append(guarded("5. API keys", lambda: row_api_keys(root / "keys")))
    rows.append(guarded("6. graceful shutdown", lambda: row_graceful_shutdown(root / "shutdown", body)))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--body", type=Path, default=DEFAULT_BODY,
                        help="the 40k-face body (python bench/body_fixture.py --out out/ --faces 40000)")
    args = parser.parse_args()
    body = args.body.read_bytes()
    started = time.perf_counter()
    load_before = load_text()
    root = Path(tempfile.mkdtemp(prefix="quadfield-limits-"))
    try:
        rows = measure_all(root, body)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    failed = sum(not r.passed for r in rows)
    print(f"Command: `{COMMAND}` ({load_before} at the start, {load_text()} at the end; "
          f"{time.perf_counter() - started:.0f} s in all)\n")
    print(table(rows))
    print(f"\n{len(rows) - failed} passed, {failed} failed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
