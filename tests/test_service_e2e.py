"""End to end against a real ``quadfield serve`` (uvicorn) process on 127.0.0.1."""
from __future__ import annotations

import os
import signal
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from meshes import body_triangles
from service_helpers import assert_glb_reloads, assert_quad_obj, wait_for_job, wait_until_running
from service_inputs import obj_bytes, small_torus
from service_server import live_server

pytestmark = pytest.mark.slow
BODY_FACES = 5000


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("e2e"), QUADFIELD_SYNC_TIME_LIMIT_S="300") as (url, proc):
        with httpx.Client(base_url=url, timeout=300) as client:
            yield client, proc


@pytest.fixture(scope="module")
def body_obj(makehuman_body):
    return obj_bytes(*body_triangles(BODY_FACES))


def submit(client, content, query="method=curvature"):
    r = client.post(f"/v1/jobs?{query}", files={"file": ("m.obj", content)})
    assert r.status_code == 202, r.text
    return r.json()["id"]


def test_docs_served_without_checkpoint(server):
    client, _ = server
    assert client.get("/docs").status_code == 200
    assert client.get("/readyz").json()["methods"] == ["curvature"]


def test_makehuman_body_obj_and_glb(server, body_obj):
    client, _ = server
    r = client.post("/v1/quadmesh?method=curvature", files={"file": ("body.obj", body_obj)})
    assert r.status_code == 200, r.text
    n = assert_quad_obj(r.text)
    assert n > 200
    r = client.post("/v1/quadmesh?method=curvature&format=glb", files={"file": ("body.obj", body_obj)})
    assert r.status_code == 200, r.text
    assert_glb_reloads(r.content, int(r.headers["x-quadfield-quads"]))


def test_job_api_end_to_end(server, body_obj):
    client, _ = server
    job_id = submit(client, body_obj)
    job = wait_for_job(client.get, job_id, timeout=300)
    assert job["status"] == "succeeded", job["error"]
    assert job["quality"]["hausdorff"]["two_sided"] < 0.05
    assert client.get(f"/v1/jobs/{job_id}/field").json()["num_faces"] == job["report"]["input"]["faces"]
    assert assert_quad_obj(client.get(f"/v1/jobs/{job_id}/quadmesh").text) == job["quality"]["faces"]
    assert_glb_reloads(client.get(f"/v1/jobs/{job_id}/quadmesh?format=glb").content, job["quality"]["faces"])


def test_twenty_concurrent_jobs(server):
    client, _ = server
    mesh = small_torus()
    with ThreadPoolExecutor(20) as ex:
        ids = list(ex.map(lambda _: submit(client, mesh), range(20)))
    assert len(set(ids)) == 20
    jobs = [wait_for_job(client.get, job_id, timeout=300) for job_id in ids]
    assert [j["status"] for j in jobs] == ["succeeded"] * 20, [j["error"] for j in jobs if j["error"]]
    assert len({j["quality"]["faces"] for j in jobs}) == 1  # same input, same answer
    metrics = client.get("/metrics").text
    assert "quadfield_queue_depth 0.0" in metrics


def test_killed_worker_fails_only_its_job(server, body_obj):
    client, _ = server
    job_id = submit(client, body_obj)
    job = wait_until_running(client.get, job_id)
    assert job["status"] == "running", job
    os.kill(job["worker"]["pid"], signal.SIGKILL)
    job = wait_for_job(client.get, job_id, timeout=60)
    assert job["status"] == "failed"
    assert job["error"]["code"] == "worker_crashed" and "SIGKILL" in job["error"]["detail"]
    assert client.get("/healthz").status_code == 200
    after = wait_for_job(client.get, submit(client, small_torus()), timeout=120)
    assert after["status"] == "succeeded", after["error"]


def _chunked_upload(url: str, limit_bytes: int) -> tuple[bytes, int]:
    """Stream a chunked multipart body of up to 4× the limit over a raw socket; (response head, bytes sent)."""
    import select
    import socket
    from urllib.parse import urlsplit

    host, port = urlsplit(url).hostname, urlsplit(url).port
    head = (f"POST /v1/quadmesh?method=curvature HTTP/1.1\r\nHost: {host}\r\nTransfer-Encoding: chunked\r\n"
            "Content-Type: multipart/form-data; boundary=b\r\n\r\n").encode()
    part = b'--b\r\nContent-Disposition: form-data; name="file"; filename="m.obj"\r\n\r\n'
    chunk = b"#" * (1 << 20)
    sent = 0
    with socket.create_connection((host, port), timeout=10) as sock:
        sock.sendall(head + b"%x\r\n" % len(part) + part + b"\r\n")
        try:
            while sent < 4 * limit_bytes and not select.select([sock], [], [], 0)[0]:
                sock.sendall(b"%x\r\n" % len(chunk) + chunk + b"\r\n")
                sent += len(chunk)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            pass  # the server answered and closed: what it read is what was sent so far
        response = b""
        try:
            while (data := sock.recv(65536)):  # the server closes after its answer
                response += data
        except ConnectionResetError:  # it closed with our unread bytes in flight: the kernel may drop its answer
            pass
        return response, sent


def test_a_chunked_upload_past_the_limit_is_stopped_while_it_streams(server):
    client, _ = server
    limit = 64 * 1024 * 1024  # the server's default QUADFIELD_MAX_UPLOAD_BYTES
    response, sent = _chunked_upload(str(client.base_url), limit)
    # the server stops reading at the limit and answers 413; when it closes with the client's bytes still
    # in flight, the reset may reach the client before the answer does, so an empty answer is a reset
    assert response == b"" or (response.startswith(b"HTTP/1.1 413") and b"upload_too_large" in response), response[:300]
    assert sent < limit + 32 * 1024 * 1024, f"the client sent {sent} bytes before the server stopped it (limit {limit})"
    assert client.get("/healthz").status_code == 200
