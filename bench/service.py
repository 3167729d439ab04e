"""The user's view of speed: a learned quad mesh over HTTP against Instant Meshes, end to end.

    .venv/bin/python bench/service.py [--sizes 10000 40000 160000] [--repeats 5] [--large-repeats 3] [--memory-faces 200000]

Starts a real ``quadfield serve --workers 2`` on 127.0.0.1 (random free port, its own temp
QUADFIELD_DATA_DIR, the repository's checkpoint, synchronous limits raised to 200 000 faces and
300 s, every other QUADFIELD_* variable of the caller dropped so the defaults apply). For each
MakeHuman body size it times, on the client's wall clock, the round trip of the synchronous
``POST /v1/quadmesh?method=learned`` (with the default symmetry=auto, which quadrangulates one half of the
mirror-symmetric body and mirrors it, and with symmetry=none, the same work as Instant Meshes) and
``?method=curvature`` (one untimed warm-up request, then
the median of the timed runs), runs the same request once as a job to read its stage timings
(the round trip minus their sum is the HTTP, queue and export overhead), and times Instant Meshes
(pynanoinstantmeshes, in this process, warm) on the same mesh for as many quads. It prints the
rows as it goes, the growth of the learned request per n ln n, and a final markdown table. Last, a
learned job (symmetry=none) on a body of ``--memory-faces`` triangles gives the peak memory of its worker process
(VmHWM from /proc, read every 20 ms while it runs; the server shows worker PIDs for this). The
server is stopped however the run ends.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import shlex
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
from live_service import REPO, Server, running

sys.path.insert(0, str(REPO))  # core/ and training/ from this checkout, as the server gets them (PYTHONPATH)

from core.mesh.quadmesh import write_obj  # noqa: E402
from training.expert_body import body_triangles  # noqa: E402

CHECKPOINT = REPO / "models" / "default.pt"
#: (method, symmetry) of the timed requests: the defaults (symmetry auto: the body is mirror-symmetric, so one half
#: is quadrangulated and mirrored), the learned request without symmetry (the same work as Instant Meshes), curvature
REQUESTS = (("learned", "auto"), ("learned", "none"), ("curvature", "auto"))
DEFAULT_SIZES = (10000, 40000, 160000)
#: sizes above this get ``--large-repeats`` timed runs instead of ``--repeats`` (keeps the default run short)
LARGE_SIZE = 100_000
SYNC_MAX_FACES = 200_000
SYNC_TIME_LIMIT_S = 300.0
REQUEST_TIMEOUT_S = SYNC_TIME_LIMIT_S + 60.0
START_TIMEOUT_S = 120.0
POLL_PERIOD_S = 0.2
MEMORY_POLL_S = 0.02
DEFAULT_MEMORY_FACES = 200_000
#: the issue's bound on one worker's peak memory at DEFAULT_MEMORY_FACES, 1 GiB
MEMORY_GOAL_MIB = 1024
#: the job's top-level stages (service/pipeline.py and core/pipeline.py); ``quadrangulate.*`` are inside ``quadrangulate``
STAGES = ("load", "field", "symmetry", "quadrangulate", "quality")


@dataclass
class Body:
    """One benchmark mesh: its triangles and their OBJ upload."""

    vertices: np.ndarray
    faces: np.ndarray
    obj: bytes

    @property
    def n(self) -> int:
        return len(self.faces)


@dataclass
class Row:
    """One size and method: our round trip, Instant Meshes on the same mesh, the job's stages."""

    body: Body
    method: str
    symmetry: str
    runs: int
    ours_s: float
    quads: int
    im_s: float
    im_cpu_s: float
    im_quads: int
    stages: dict[str, float]

    @property
    def ratio(self) -> float:
        return self.ours_s / self.im_s

    @property
    def overhead_s(self) -> float:
        """Round trip minus the job's top-level stages: HTTP, upload, queue, fork, export, download."""
        return self.ours_s - sum(self.stages.get(s, 0.0) for s in STAGES)


# --------------------------------------------------------------------------- the server


def speed_server(root: Path) -> Server:
    """The repository's checkpoint (so method=learned works), synchronous limits raised for the 160k body; ready on /readyz."""
    env = {"QUADFIELD_CHECKPOINT": str(CHECKPOINT), "QUADFIELD_SYNC_MAX_FACES": str(SYNC_MAX_FACES),
           "QUADFIELD_SYNC_TIME_LIMIT_S": str(SYNC_TIME_LIMIT_S), "QUADFIELD_EXPOSE_WORKER": "true"}
    return Server(root, env, ready_path="/readyz", start_timeout_s=START_TIMEOUT_S)


# --------------------------------------------------------------------------- requests


def post_quadmesh(client: httpx.Client, path: str, body: Body, method: str, symmetry: str = "auto") -> httpx.Response:
    """POST the body's OBJ to ``path`` (``/v1/quadmesh`` or ``/v1/jobs``) with ``method`` and ``symmetry``; raises on an error status."""
    response = client.post(path, params={"method": method, "symmetry": symmetry}, files={"file": ("body.obj", body.obj, "text/plain")})
    if response.status_code >= 400:
        raise RuntimeError(f"POST {path}?method={method}&symmetry={symmetry} ({body.n} faces): {response.status_code} {response.text[:500]}")
    return response


def round_trip(client: httpx.Client, body: Body, method: str, symmetry: str) -> tuple[float, int]:
    """Wall seconds of one synchronous request, upload to last byte of the quad mesh, and its quad count."""
    started = time.perf_counter()
    response = post_quadmesh(client, "/v1/quadmesh", body, method, symmetry)
    seconds = time.perf_counter() - started
    return seconds, int(response.headers["X-Quadfield-Quads"])


def median_round_trip(client: httpx.Client, body: Body, method: str, symmetry: str, runs: int) -> tuple[float, int]:
    """One untimed warm-up request, then the median of ``runs`` timed ones; with the quad count."""
    round_trip(client, body, method, symmetry)
    timed = [round_trip(client, body, method, symmetry) for _ in range(runs)]
    return statistics.median(s for s, _ in timed), timed[-1][1]


def job_timings(client: httpx.Client, body: Body, method: str, symmetry: str) -> dict[str, float]:
    """The same request as a job (POST /v1/jobs, poll GET /v1/jobs/{id}): its per-stage seconds."""
    job_id = post_quadmesh(client, "/v1/jobs", body, method, symmetry).json()["id"]
    deadline = time.monotonic() + REQUEST_TIMEOUT_S
    while time.monotonic() < deadline:
        doc = client.get(f"/v1/jobs/{job_id}").json()
        if doc["status"] == "succeeded":
            return doc["timings"]
        if doc["status"] == "failed":
            raise RuntimeError(f"job {job_id} ({method}, {body.n} faces) failed: {doc.get('error')}")
        time.sleep(POLL_PERIOD_S)
    raise RuntimeError(f"job {job_id} ({method}, {body.n} faces) did not finish within {REQUEST_TIMEOUT_S:g} s")


def peak_rss_mib(pid: int) -> float | None:
    """VmHWM (the process's peak resident memory so far) in MiB, None once the process has gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    kb = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmHWM:")), None)
    return None if kb is None else kb / 1024


def job_peak_memory(client: httpx.Client, body: Body, method: str) -> tuple[float, int]:
    """Peak memory (MiB) of the worker process that runs one job of ``body``, and the job's quads.

    Read every MEMORY_POLL_S while the job runs, so the last reading is at most that long before the process ends.
    """
    job_id = post_quadmesh(client, "/v1/jobs", body, method, "none").json()["id"]  # the whole body, no half
    peak, deadline = 0.0, time.monotonic() + REQUEST_TIMEOUT_S
    while time.monotonic() < deadline:
        doc = client.get(f"/v1/jobs/{job_id}").json()
        pid = (doc.get("worker") or {}).get("pid")
        if pid and doc["status"] == "running":
            peak = max(peak, peak_rss_mib(pid) or 0.0)
        if doc["status"] == "succeeded":
            return peak, int(doc["quality"]["faces"])
        if doc["status"] == "failed":
            raise RuntimeError(f"job {job_id} ({method}, {body.n} faces) failed: {doc.get('error')}")
        time.sleep(MEMORY_POLL_S)
    raise RuntimeError(f"job {job_id} ({method}, {body.n} faces) did not finish within {REQUEST_TIMEOUT_S:g} s")


# --------------------------------------------------------------------------- Instant Meshes


@contextlib.contextmanager
def native_stdout_silenced() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null for the block: Instant Meshes' C++ logs every step there."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def instant_meshes(body: Body, quads: int) -> tuple[float, float, int]:
    """Wall and CPU seconds (all its threads) of one Instant Meshes run for about ``quads`` quads, and its quad count.

    Instant Meshes subdivides its quad-dominant result once into pure quads, so it is asked for a
    quarter of the faces to end near ``quads``.
    """
    import pynanoinstantmeshes as im

    V32, F32 = body.vertices.astype(np.float32), body.faces.astype(np.uint32)
    with native_stdout_silenced():
        wall, cpu = time.perf_counter(), time.process_time()
        _, faces = im.remesh(V32, F32, -1, face_count=max(quads // 4, 1), deterministic=True)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return wall, cpu, len(faces)


def median_instant_meshes(body: Body, quads: int, runs: int) -> tuple[float, float, int]:
    """Median wall and CPU seconds of ``runs`` Instant Meshes runs (warmed up once before), and its quad count."""
    timed = [instant_meshes(body, quads) for _ in range(runs)]
    return statistics.median(t[0] for t in timed), statistics.median(t[1] for t in timed), timed[-1][2]


# --------------------------------------------------------------------------- the run


def make_body(requested: int, tmp: Path) -> Body:
    """The MakeHuman body remeshed to about ``requested`` triangles, with its OBJ as written by core.mesh.quadmesh."""
    V, F = body_triangles(requested)
    path = tmp / f"body_{requested}.obj"
    write_obj(path, V, F)
    return Body(V, F, path.read_bytes())


def measure_size(client: httpx.Client, body: Body, runs: int) -> list[Row]:
    """Every request of REQUESTS on one body: round trips, the job's stages, Instant Meshes asked for the same quad count.

    The methods choose very different quad sizes, so each is compared with Instant Meshes at its own count.
    """
    rows = []
    for method, symmetry in REQUESTS:
        ours_s, quads = median_round_trip(client, body, method, symmetry, runs)
        stages = job_timings(client, body, method, symmetry)
        rows.append(Row(body, method, symmetry, runs, ours_s, quads, *median_instant_meshes(body, quads, runs), stages))
        print_row(rows[-1])
    return rows


def print_row(row: Row) -> None:
    """The row's times and its stage breakdown as soon as it is measured."""
    subs = ", ".join(f"{k.split('.', 1)[1]} {v:.2f}" for k, v in row.stages.items() if k.startswith("quadrangulate."))
    top = ", ".join(f"{s} {row.stages.get(s, 0.0):.2f}" for s in STAGES)
    print(f"{row.body.n:>7} triangles  {row.method:<9} symmetry {row.symmetry:<4}  ours {row.ours_s:6.2f} s ({row.quads} quads, median of {row.runs})  "
          f"IM {row.im_s:6.2f} s wall / {row.im_cpu_s:.2f} s CPU ({row.im_quads} quads)  ratio {row.ratio:.2f}x", flush=True)
    print(f"{'':>19}job stages (s): {top}; overhead {row.overhead_s:.2f}; quadrangulate = {subs}", flush=True)


def seconds_per_nlogn(row: Row) -> float:
    """Microseconds of the round trip per n ln n (n = triangles): flat means n log n growth."""
    return 1e6 * row.ours_s / (row.body.n * math.log(row.body.n))


def print_growth(rows: list[Row]) -> None:
    """How the learned request's seconds per n ln n change from the smallest to the largest body (goal <= 1)."""
    for symmetry in ("auto", "none"):
        learned = sorted((r for r in rows if r.method == "learned" and r.symmetry == symmetry), key=lambda r: r.body.n)
        if len(learned) < 2:
            continue
        first, last = learned[0], learned[-1]
        ratio = seconds_per_nlogn(last) / seconds_per_nlogn(first)
        print(f"\ngrowth of the learned request with symmetry {symmetry}, {first.body.n} -> {last.body.n} triangles: "
              f"{seconds_per_nlogn(first):.3f} -> {seconds_per_nlogn(last):.3f} us per n ln n, ratio {ratio:.2f} "
              f"(goal <= 1: no worse than n log n) -> {'pass' if ratio <= 1 else 'FAIL'}")


def table(rows: list[Row]) -> str:
    """The final markdown table: one line per size and method."""
    lines = [
        "| triangles | method | symmetry | runs | ours s (median) | IM s (median) | ours/IM | our quads | IM quads | IM CPU s "
        "| load s | field s | symmetry s | quadrangulate s | quality s | overhead s |",
        "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        stages = " | ".join(f"{r.stages.get(s, 0.0):.2f}" for s in STAGES)
        lines.append(f"| {r.body.n} | {r.method} | {r.symmetry} | {r.runs} | {r.ours_s:.2f} | {r.im_s:.2f} | {r.ratio:.2f} | {r.quads} "
                     f"| {r.im_quads} | {r.im_cpu_s:.2f} | {stages} | {r.overhead_s:.2f} |")
    return "\n".join(lines)


def load_text() -> str:
    """The 1/5/15-minute load averages and the CPU count, for the record."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} CPUs"


def runs_for(n: int, repeats: int, large_repeats: int) -> int:
    """Timed runs for a body of ``n`` triangles: fewer above LARGE_SIZE, where one request takes tens of seconds."""
    return large_repeats if n > LARGE_SIZE else repeats


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES), help="body triangle counts (about)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per size and method (median)")
    parser.add_argument("--large-repeats", type=int, default=3, help=f"timed runs for sizes above {LARGE_SIZE}")
    parser.add_argument("--memory-faces", type=int, default=DEFAULT_MEMORY_FACES,
                        help="body size (triangles, about) of the peak-memory job; 0 skips it")
    return parser.parse_args()


def main() -> int:
    args = parse_args()
    command = ".venv/bin/python bench/service.py " + shlex.join(sys.argv[1:])
    started = time.perf_counter()
    print(f"Command: `{command.strip()}`\nStart: {load_text()}", flush=True)
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="quadfield-speed-") as tmp:
        bodies = [make_body(n, Path(tmp)) for n in sorted(args.sizes)]
        instant_meshes(bodies[0], bodies[0].n // 2)  # warm-up: the first call in a process pays its one-time setup
        with running(speed_server(Path(tmp))) as server, httpx.Client(base_url=server.url, timeout=REQUEST_TIMEOUT_S) as client:
            for body in bodies:
                rows += measure_size(client, body, runs_for(body.n, args.repeats, args.large_repeats))
            memory = None
            if args.memory_faces:
                big = make_body(args.memory_faces, Path(tmp))
                memory = (big, *job_peak_memory(client, big, "learned"))
    print_growth(rows)
    if memory is not None:
        big, peak_mib, quads = memory
        print(f"peak memory of the worker process, learned job on {big.n} triangles ({quads} quads): {peak_mib:.0f} MiB "
              f"(goal <= {MEMORY_GOAL_MIB} MiB) -> {'pass' if peak_mib <= MEMORY_GOAL_MIB else 'FAIL'}")
    if any(b.n > LARGE_SIZE for b in bodies) and args.large_repeats != args.repeats:
        print(f"sizes above {LARGE_SIZE} triangles: median of {args.large_repeats} runs (not {args.repeats}), to keep the run short")
    print(f"\n{table(rows)}\n")
    print(f"End: {load_text()}; {time.perf_counter() - started:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
