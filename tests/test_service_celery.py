"""The scale-out path: API -> Redis -> ``quadfield worker`` (Celery) -> API, on loopback."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

import pytest
from fastapi.testclient import TestClient
from service_helpers import assert_quad_obj, make_settings, wait_for_job
from service_inputs import obj_bytes, small_torus
from service_server import QUADFIELD, REPO, free_port, service_env, stop, wait_until

from service.app import create_app

pytestmark = pytest.mark.slow
REDIS = shutil.which("redis-server")
if REDIS is None:
    pytest.skip("redis-server is not installed (.ci/run installs it; locally: apt-get install redis-server)", allow_module_level=True)


@pytest.fixture(scope="module")
def redis_url(tmp_path_factory):
    import redis

    port = free_port()
    work = tmp_path_factory.mktemp("redis")
    proc = subprocess.Popen(
        [REDIS, "--bind", "127.0.0.1", "--port", str(port), "--save", "", "--appendonly", "no", "--dir", str(work)],
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )
    url = f"redis://127.0.0.1:{port}/0"
    try:
        wait_until(lambda: redis.Redis.from_url(url).ping(), 20, "redis-server", proc)
        yield url
    finally:
        stop(proc)


@pytest.fixture(scope="module")
def worker(redis_url, tmp_path_factory):
    work = tmp_path_factory.mktemp("worker")
    log = work / "worker.log"
    env = service_env(work, QUADFIELD_REDIS_URL=redis_url, QUADFIELD_JOB_TIME_LIMIT_S="120")
    with open(log, "wb") as out:
        proc = subprocess.Popen([*QUADFIELD, "worker", "--concurrency", "2"],
                                cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        wait_until(lambda: b"ready." in log.read_bytes(), 60, "quadfield worker", proc, log)
        yield proc
    finally:
        stop(proc)


@pytest.fixture(scope="module")
def client(redis_url, worker, tmp_path_factory):
    settings = make_settings(tmp_path_factory.mktemp("celery-api"), redis_url=redis_url, celery_poll_s=0.1, expose_worker=True)
    with TestClient(create_app(settings)) as c:
        yield c


def submit(client, content):
    r = client.post("/v1/jobs?method=curvature", files={"file": ("m.obj", content)})
    assert r.status_code == 202, r.text
    return r.json()["id"]


def test_readyz_reports_celery_backend(client):
    assert client.get("/readyz").json()["backend"] == "celery"


def test_jobs_run_on_the_celery_worker(client, worker):
    ids = [submit(client, small_torus()) for _ in range(3)]
    jobs = [wait_for_job(client.get, job_id, timeout=120) for job_id in ids]
    assert [j["status"] for j in jobs] == ["succeeded"] * 3, [j["error"] for j in jobs]
    for job in jobs:
        assert job["worker"]["backend"] == "celery" and job["worker"]["pid"] not in (os.getpid(), worker.pid)
        assert set(job["timings"]) >= {"load", "field", "quadrangulate", "quality"}
        assert assert_quad_obj(client.get(f"/v1/jobs/{job['id']}/quadmesh").text) == job["quality"]["faces"]
        assert client.get(f"/v1/jobs/{job['id']}/field").json()["num_faces"] == 256


def test_killed_celery_child_fails_its_job(client):
    from meshes import torus

    job_id = submit(client, obj_bytes(*torus(64, 32, quads=False)))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] == "running" and (job["worker"] or {}).get("pid"):
            break
        time.sleep(0.01)
    assert job["status"] == "running", job
    os.kill(job["worker"]["pid"], signal.SIGKILL)
    job = wait_for_job(client.get, job_id, timeout=60)
    assert job["status"] == "failed" and job["error"]["code"] == "worker_crashed", job["error"]
    after = wait_for_job(client.get, submit(client, small_torus()), timeout=120)
    assert after["status"] == "succeeded", after["error"]


def test_worker_needs_a_redis_url(tmp_path):
    env = service_env(tmp_path)
    env.pop("QUADFIELD_REDIS_URL", None)
    r = subprocess.run([*QUADFIELD, "worker"], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "QUADFIELD_REDIS_URL" in r.stderr and "Traceback" not in r.stderr
