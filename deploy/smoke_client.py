#!/usr/bin/env python3
"""Smoke test of a running quadfield stack (standard library only, so it runs on any host python3).

GET /healthz; POST an icosphere (a small closed triangle mesh, made here) to /v1/jobs with
method=curvature, so it goes through Redis to a Celery worker; poll GET /v1/jobs/{id} until it has
finished; fetch the quad mesh (OBJ) back and check it has `f a b c d` quad lines.
Usage: smoke_client.py BASE_URL [--timeout SECONDS]
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
import urllib.error
import urllib.request
import uuid


def log(msg: str) -> None:
    print(f"[smoke-client {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def icosphere(subdivisions: int = 2) -> tuple[list[tuple[float, float, float]], list[tuple[int, int, int]]]:
    """A unit icosphere: 20 * 4**subdivisions triangles, closed and manifold."""
    t = (1 + math.sqrt(5)) / 2
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
             (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    verts = [_unit(v) for v in verts]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
             (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(subdivisions):
        midpoint: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = (_midpoint(verts, midpoint, p, q) for p, q in ((a, b), (b, c), (c, a)))
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return verts, faces


def _midpoint(verts: list, cache: dict, a: int, b: int) -> int:
    """Index of the (projected) midpoint of edge a-b, added to verts once per edge."""
    key = (min(a, b), max(a, b))
    if key not in cache:
        verts.append(_unit(tuple((p + q) / 2 for p, q in zip(verts[a], verts[b]))))
        cache[key] = len(verts) - 1
    return cache[key]


def _unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


def obj_text(verts, faces) -> str:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def request(method: str, url: str, body: bytes | None = None, headers: dict | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(url, data=body, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def multipart(field: str, filename: str, content: bytes) -> tuple[bytes, str]:
    boundary = uuid.uuid4().hex
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"{field}\"; filename=\"{filename}\"\r\n"
            f"Content-Type: application/octet-stream\r\n\r\n").encode() + content + f"\r\n--{boundary}--\r\n".encode()
    return body, f"multipart/form-data; boundary={boundary}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("base_url")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the job")
    args = ap.parse_args()
    base = args.base_url.rstrip("/")

    code, body = request("GET", f"{base}/healthz")
    log(f"GET /healthz -> {code} {body.decode(errors='replace').strip()}")
    if code != 200:
        return 1

    verts, faces = icosphere(2)
    mesh = obj_text(verts, faces).encode()
    log(f"icosphere: {len(verts)} vertices, {len(faces)} triangles ({len(mesh)} bytes of OBJ)")
    data, ctype = multipart("file", "icosphere.obj", mesh)
    code, body = request("POST", f"{base}/v1/jobs?method=curvature", data, {"Content-Type": ctype})
    log(f"POST /v1/jobs?method=curvature -> {code} {body.decode(errors='replace').strip()}")
    if code != 202:
        return 1
    created = json.loads(body)
    job_id = created["id"]

    deadline = time.monotonic() + args.timeout
    last = None
    while True:
        code, body = request("GET", f"{base}{created['links']['self']}")
        job = json.loads(body)
        seen = (job.get("status"), job.get("stage"))
        if seen != last:
            log(f"GET /v1/jobs/{job_id} -> {code} status={job.get('status')} stage={job.get('stage')} "
                f"progress={job.get('progress')}")
            last = seen
        if job.get("status") in ("succeeded", "failed"):
            break
        if time.monotonic() > deadline:
            log(f"FAIL: job did not finish within {args.timeout:.0f} s")
            return 1
        time.sleep(0.5)
    log(f"job finished: status={job['status']} worker={json.dumps(job.get('worker'))}")
    log(f"timings={json.dumps(job.get('timings'))}")
    if job["status"] != "succeeded":
        log(f"FAIL: job error {json.dumps(job.get('error'))}")
        return 1
    worker = job.get("worker") or {}
    if worker.get("backend") != "celery":
        log(f"FAIL: the job did not run on a Celery worker (worker={worker})")
        return 1

    code, body = request("GET", f"{base}{created['links']['quadmesh_obj']}")
    text = body.decode(errors="replace")
    quads = [ln for ln in text.splitlines() if re.fullmatch(r"f( \d+(/\S*)?){4}", ln.strip())]
    others = [ln for ln in text.splitlines() if ln.startswith("f ") and ln not in quads]
    nverts = sum(1 for ln in text.splitlines() if ln.startswith("v "))
    log(f"GET {created['links']['quadmesh_obj']} -> {code}, {len(text)} bytes: {nverts} vertices, "
        f"{len(quads)} quad faces, {len(others)} other faces; first quad: {quads[0] if quads else None!r}")
    quality_faces = (job.get("quality") or {}).get("faces")
    if code != 200 or not quads or others:
        log("FAIL: the quad mesh has no quad faces (or faces that are not quads)")
        return 1
    if quality_faces is not None and quality_faces != len(quads):
        log(f"FAIL: the job reports {quality_faces} faces, the OBJ has {len(quads)}")
        return 1
    where = f" ({worker['host']} pid {worker['pid']})" if worker.get("host") else ""
    log(f"OK: the job went through Redis to a Celery worker{where} and came back as {len(quads)} quads")
    return 0


if __name__ == "__main__":
    sys.exit(main())
