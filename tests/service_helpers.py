"""Fixtures-in-functions for the service tests: apps on temporary data dirs, polling, OBJ parsing."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from service.settings import Settings

FINISHED = ("succeeded", "failed")


def make_settings(tmp_path: Path, **overrides) -> Settings:
    base = dict(
        data_dir=tmp_path / "service",
        checkpoint=tmp_path / "no-checkpoint.pt",  # deterministic: learned unavailable unless a test says otherwise
        workers=2,
        max_faces=5000,
        sync_max_faces=1000,
        max_upload_bytes=1_000_000,
        sync_time_limit_s=120,
        job_time_limit_s=120,
        shutdown_grace_s=2,
    )
    base.update(overrides)
    return Settings(**base)


def wait_for_job(get, job_id: str, timeout: float = 120.0) -> dict:
    """Poll GET /v1/jobs/{id} (``get`` is client.get) until it has finished."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = get(f"/v1/jobs/{job_id}").json()
        if job["status"] in FINISHED:
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish within {timeout} s: {job}")


def wait_until_running(get, job_id: str, timeout: float = 60.0) -> dict:
    """Poll GET /v1/jobs/{id} until a worker process runs it; the job as last seen."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = get(f"/v1/jobs/{job_id}").json()
        if job["status"] == "running" and job["worker"]:
            break
        time.sleep(0.005)
    return job


def parse_obj_quads(text: str) -> tuple[np.ndarray, list[list[int]]]:
    verts, faces = [], []
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts and parts[0] == "f":
            faces.append([int(t.split("/")[0]) - 1 for t in parts[1:]])
    return np.asarray(verts), faces


def assert_quad_obj(text: str) -> int:
    """The OBJ is a non-empty pure quad mesh with valid indices; returns the quad count."""
    verts, faces = parse_obj_quads(text)
    assert faces, "no faces in the OBJ"
    assert all(len(f) == 4 for f in faces), "the OBJ has faces that are not quads"
    idx = np.asarray(faces)
    assert idx.min() >= 0 and idx.max() < len(verts)
    assert np.isfinite(verts).all()
    return len(faces)


def assert_glb_reloads(data: bytes, num_quads: int) -> None:
    """The GLB reloads with trimesh: triangles (2 per quad), a wireframe, and the quads in extras."""
    import io

    import trimesh

    scene = trimesh.load(io.BytesIO(data), file_type="glb")
    meshes = [g for g in scene.geometry.values() if isinstance(g, trimesh.Trimesh)]
    paths = [g for g in scene.geometry.values() if isinstance(g, trimesh.path.Path3D)]
    assert len(meshes) == 1 and len(paths) == 1
    assert len(meshes[0].faces) == 2 * num_quads
    quads = np.asarray(meshes[0].metadata["quadfield"]["quads"])
    assert quads.shape == (num_quads, 4)


def error_of(client, response) -> tuple[int, str, str]:
    """(status, code, detail) of a refused request; a job accepted with 202 is waited for, and its failure's
    code stands for the request's (with the status the synchronous endpoints give that code)."""
    from service.errors import status_of

    if response.status_code == 202:
        job = wait_for_job(client.get, response.json()["id"])
        assert job["status"] == "failed", job
        return status_of(job["error"]["code"]), job["error"]["code"], job["error"]["detail"]
    body = response.json()
    return response.status_code, body["error"], body["detail"]
