"""Routes of the service through TestClient: validation, errors, limits, sync endpoints, jobs."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from meshes import torus
from service_helpers import assert_glb_reloads, assert_quad_obj, error_of, make_settings, wait_for_job, wait_until_running
from service_inputs import BAD_INPUTS, obj_bytes, small_torus

from service.app import create_app
from service.settings import Settings
from service.store import JobStore

QUAD_TORUS = (24, 12)  # 576 triangles: under the sync limit of these tests


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(make_settings(tmp_path_factory.mktemp("api"), expose_worker=True))
    with TestClient(app) as c:
        yield c


def post_mesh(client, path, content, filename="m.obj", query="method=curvature", **extra):
    files = {"file": (filename, content)}
    files.update(extra.pop("files", {}))
    return client.post(f"{path}?{query}", files=files, **extra)


def test_health_ready_model(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    r = client.get("/readyz")
    assert r.status_code == 503
    body = r.json()
    assert body["ready"] is False and body["methods"] == ["curvature"] and "checkpoint" in body["detail"].lower()
    m = client.get("/v1/model").json()
    assert m["loaded"] is False and m["path"].endswith("no-checkpoint.pt")


def test_docs_and_openapi(client):
    assert client.get("/docs").status_code == 200
    paths = client.get("/openapi.json").json()["paths"]
    for p in ("/v1/quadmesh", "/v1/fields", "/v1/jobs", "/v1/jobs/{job_id}", "/v1/jobs/{job_id}/field",
              "/v1/jobs/{job_id}/quadmesh", "/healthz", "/readyz", "/v1/model", "/metrics"):
        assert p in paths


@pytest.mark.parametrize("endpoint", ["/v1/quadmesh", "/v1/fields", "/v1/jobs"])
@pytest.mark.parametrize("name,filename,content,status,code", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_inputs_are_4xx_with_detail(client, endpoint, name, filename, content, status, code):
    """The synchronous endpoints answer with the code; the job API does too when the bytes alone show the
    problem, else it accepts the job, whose worker fails it with the same code and a sentence."""
    got_status, got_code, detail = error_of(client, post_mesh(client, endpoint, content, filename))
    assert (got_status, got_code) == (status, code), detail
    assert isinstance(detail, str) and len(detail) > 10


def test_a_mesh_too_small_for_any_quad_is_a_422_with_the_reason(client):
    one_triangle = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    r = post_mesh(client, "/v1/quadmesh", one_triangle)
    assert r.status_code == 422 and r.json()["error"] == "no_quads" and "Use a smaller scale" in r.json()["detail"]
    assert post_mesh(client, "/v1/fields", one_triangle).status_code == 200  # its field is fine


def test_format_field_overrides_missing_extension(client):
    r = client.post("/v1/fields?method=curvature", files={"file": ("mesh", small_torus())}, data={"format": "obj"})
    assert r.status_code == 200 and r.json()["num_faces"] == 256


def test_limits(client):
    big = obj_bytes(*torus(*QUAD_TORUS[::-1], quads=False)) + b"#" * 1_000_000
    r = post_mesh(client, "/v1/quadmesh", big)
    assert r.status_code == 413 and r.json()["error"] == "upload_too_large"
    r = post_mesh(client, "/v1/quadmesh", b"#" * 3_200_000)  # past the whole-body limit: refused before parsing
    assert r.status_code == 413 and r.json()["error"] == "upload_too_large"
    sync_too_big = obj_bytes(*torus(48, 24, quads=False))  # 2304 faces > sync limit 1000
    for path in ("/v1/quadmesh", "/v1/fields"):
        r = post_mesh(client, path, sync_too_big)
        assert r.status_code == 413 and r.json()["error"] == "too_many_faces"
        assert "/v1/jobs" in r.json()["detail"]
    r = post_mesh(client, "/v1/jobs", obj_bytes(*torus(64, 48, quads=False)))  # 6144 > job limit 5000
    assert r.status_code == 413 and r.json()["error"] == "too_many_faces"
    r = post_mesh(client, "/v1/quadmesh", small_torus(), query="method=curvature&target_faces=0")
    assert r.status_code == 422 and r.json()["error"] == "invalid_parameter"  # out of range, as the command line says
    r = post_mesh(client, "/v1/quadmesh", small_torus(), query="method=curvature&scale=-1")
    assert r.status_code == 422 and r.json()["error"] == "invalid_parameter"
    r = post_mesh(client, "/v1/quadmesh", small_torus(), query="method=curvature&scale=abc")
    assert r.status_code == 422 and r.json()["error"] == "invalid_request"  # not a number at all
    for up, code in (("0,0,0", "invalid_parameter"), ("a,b,c", "invalid_request"), ("1,2", "invalid_request")):
        r = post_mesh(client, "/v1/quadmesh", small_torus(), query=f"method=curvature&up={up}")
        assert r.status_code == 422 and r.json()["error"] == code, (up, r.text)
    r = post_mesh(client, "/v1/quadmesh", small_torus(), query="method=curvature&format=stl")
    assert r.status_code == 422 and "format" in r.json()["detail"]


@pytest.mark.parametrize("endpoint", ["/v1/quadmesh", "/v1/fields", "/v1/jobs"])
def test_learned_without_checkpoint_is_503(client, endpoint):
    r = post_mesh(client, endpoint, small_torus(), query="method=learned")
    assert r.status_code == 503 and r.json()["error"] == "model_unavailable"
    assert "method=curvature" in r.json()["detail"]


def test_field_endpoint_and_mismatched_field(client):
    r = post_mesh(client, "/v1/fields", small_torus())
    assert r.status_code == 200
    field = r.json()
    assert field["schema"] == "quadfield.frame_field/1" and field["num_faces"] == 256
    u = np.asarray(field["u"])
    assert u.shape == (256, 3) and np.isfinite(u).all() and (np.linalg.norm(u, axis=1) > 0).all()
    other = obj_bytes(*torus(*QUAD_TORUS, quads=False))
    for path in ("/v1/quadmesh", "/v1/jobs", "/v1/fields"):
        status, code, detail = error_of(client, post_mesh(client, path, other, files={"field": ("f.json", json.dumps(field))}))
        assert (status, code) == (422, "field_mismatch"), detail
    r = post_mesh(client, "/v1/quadmesh", small_torus(), files={"field": ("f.json", b"{not json")})
    assert r.status_code == 422 and r.json()["error"] == "invalid_field"
    r = post_mesh(client, "/v1/quadmesh", small_torus(), files={"field": ("f.json", json.dumps({"schema": "x"}))})
    assert r.status_code == 422 and r.json()["error"] == "invalid_field"


def test_unknown_job_and_route(client):
    for method, path in (("get", "/v1/jobs/nope"), ("get", "/v1/jobs/nope/field"),
                         ("get", "/v1/jobs/nope/quadmesh"), ("delete", "/v1/jobs/nope")):
        r = getattr(client, method)(path)
        assert r.status_code == 404 and r.json()["error"] == "job_not_found"
    r = client.get("/v2/whatever")
    assert r.status_code == 404 and r.json()["error"] == "not_found"
    r = client.put("/v1/jobs")
    assert r.status_code == 405 and "detail" in r.json()


def test_sync_quadmesh_obj_and_glb(client):
    mesh = obj_bytes(*torus(*QUAD_TORUS, quads=False))
    r = post_mesh(client, "/v1/quadmesh", mesh)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("model/obj")
    n = assert_quad_obj(r.text)
    assert int(r.headers["x-quadfield-quads"]) == n
    assert float(r.headers["x-quadfield-hausdorff"]) < 0.05
    r = post_mesh(client, "/v1/quadmesh", mesh, query="method=curvature&format=glb")
    assert r.status_code == 200 and r.headers["content-type"] == "model/gltf-binary"
    assert_glb_reloads(r.content, int(r.headers["x-quadfield-quads"]))


def test_uploaded_field_round_trip(client):
    """Fetch a field, edit it (rotate every frame by 45°), send it back: the quads follow the edit."""
    mesh = obj_bytes(*torus(*QUAD_TORUS, quads=False))
    field = post_mesh(client, "/v1/fields", mesh).json()
    u, v = np.asarray(field["u"]), np.asarray(field["v"])
    field["u"], field["v"] = ((u + v) / np.sqrt(2)).tolist(), ((v - u) / np.sqrt(2)).tolist()
    field.pop("local_u"), field.pop("local_v")
    r = post_mesh(client, "/v1/quadmesh", mesh, query="", files={"field": ("f.json", json.dumps(field))})
    assert r.status_code == 200, r.text
    assert_quad_obj(r.text)


def test_job_api_end_to_end(client):
    mesh = obj_bytes(*torus(*QUAD_TORUS, quads=False))
    r = post_mesh(client, "/v1/jobs", mesh)
    assert r.status_code == 202
    created = r.json()
    assert created["status"] == "queued" and r.headers["location"] == created["links"]["self"]
    job = wait_for_job(client.get, created["id"])
    assert job["status"] == "succeeded", job["error"]
    assert job["progress"] == 1.0 and job["stage"] == "done"
    assert set(job["timings"]) >= {"load", "field", "quadrangulate", "quality"}
    q = job["quality"]
    assert q["faces"] > 0 and q["vertices"] > 0
    assert q["hausdorff"]["two_sided"] < 0.05
    assert sum(q["corner_angle_deviation_deg"]["histogram"]["counts"]) == 4 * q["faces"]
    assert sum(q["aspect_ratio"]["histogram"]["counts"]) == q["faces"]
    assert job["report"]["input"]["faces"] == 576 and job["worker"]["pid"] > 0
    field = client.get(created["links"]["field"]).json()
    assert field["num_faces"] == 576
    obj = client.get(created["links"]["quadmesh_obj"])
    assert assert_quad_obj(obj.text) == q["faces"]
    glb = client.get(created["links"]["quadmesh_glb"])
    assert_glb_reloads(glb.content, q["faces"])
    metrics = client.get("/metrics").text
    assert 'quadfield_job_stage_seconds_count{stage="quadrangulate"}' in metrics
    assert 'quadfield_http_requests_total{method="POST",route="/v1/jobs",status="202"}' in metrics
    assert "quadfield_queue_depth" in metrics
    assert client.delete(created["links"]["self"]).status_code == 204
    assert client.get(created["links"]["self"]).status_code == 404


def test_results_not_ready_are_409(client, tmp_path):
    job_id = "f" * 32
    client.app.state.ctx.store.create(job_id, {}, "local")
    r = client.get(f"/v1/jobs/{job_id}/field")
    assert r.status_code == 409 and r.json()["error"] == "job_not_finished"
    client.app.state.ctx.store.update(job_id, status="failed", error_code="timeout", error_detail="The job exceeded its time limit.")
    r = client.get(f"/v1/jobs/{job_id}/quadmesh")
    assert r.status_code == 409 and "time limit" in r.json()["detail"]
    job = client.get(f"/v1/jobs/{job_id}").json()
    assert job["status"] == "failed" and job["error"]["code"] == "timeout"
    client.app.state.ctx.store.delete(job_id)


def test_store_expiry_removes_rows_and_files(tmp_path):
    store = JobStore(tmp_path / "db.sqlite3", tmp_path / "jobs")
    store.create("a", {}, "local")
    store.create("b", {}, "local")
    store.job_dir("a").mkdir()
    (store.job_dir("a") / "field.json").write_text("{}")
    now = time.time()
    store.update("a", status="succeeded", expires=now - 1)
    store.update("b", status="succeeded", expires=now + 3600)
    assert store.remove_expired(now) == 1
    assert store.get("a") is None and not store.job_dir("a").exists()
    assert store.get("b")["status"] == "succeeded"


def test_unfinished_jobs_fail_after_restart(tmp_path):
    settings = make_settings(tmp_path)
    settings.data_dir.mkdir(parents=True)
    JobStore(settings.db_path, settings.results_dir).create("left", {}, "local")
    with TestClient(create_app(settings)) as c:
        job = c.get("/v1/jobs/left").json()
    assert job["status"] == "failed" and job["error"]["code"] == "interrupted"


def test_a_job_still_running_at_shutdown_is_failed_as_interrupted_on_the_next_start(tmp_path):
    """Callbacks of a job that outlives stop() do not touch the closed store; the restart reports it."""
    from service.pool import Outcome

    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as c:
        jobs = c.app.state.ctx.jobs
        jobs.store.create("late", {}, "local")
        jobs.started("late", {"host": "h", "pid": 1, "backend": "local"})
    # the app has stopped and closed its store; the job's thread reports in only now
    jobs.progress("late", "quadrangulate", 0.5)
    jobs.finished("late", Outcome("error", code="worker_crashed", detail="killed"))
    with TestClient(create_app(settings)) as c:
        job = c.get("/v1/jobs/late").json()
    assert job["status"] == "failed" and job["error"]["code"] == "interrupted"


def test_settings_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADFIELD_MAX_FACES", "1234")
    monkeypatch.setenv("QUADFIELD_JOB_TIME_LIMIT_S", "7.5")
    monkeypatch.setenv("QUADFIELD_REDIS_URL", "redis://example:6379/0")
    s = Settings()
    assert (s.max_faces, s.job_time_limit_s, s.redis_url) == (1234, 7.5, "redis://example:6379/0")


def test_time_limits_fail_the_job_and_504_the_sync_request(tmp_path):
    settings = make_settings(tmp_path, job_time_limit_s=0.01, sync_time_limit_s=0.01)
    mesh = obj_bytes(*torus(*QUAD_TORUS, quads=False))
    with TestClient(create_app(settings)) as c:
        r = post_mesh(c, "/v1/quadmesh", mesh)
        assert r.status_code == 504 and r.json()["error"] == "timeout" and "/v1/jobs" in r.json()["detail"]
        job = wait_for_job(c.get, post_mesh(c, "/v1/jobs", mesh).json()["id"])
        assert job["status"] == "failed" and job["error"]["code"] == "timeout"
        assert "time limit" in job["error"]["detail"]
        assert c.get("/healthz").status_code == 200


def test_delete_cancels_a_running_job(client):
    job_id = post_mesh(client, "/v1/jobs", obj_bytes(*torus(64, 32, quads=False))).json()["id"]
    job = wait_until_running(client.get, job_id)
    assert job["status"] == "running"
    assert client.delete(f"/v1/jobs/{job_id}").status_code == 204
    pid = job["worker"]["pid"]
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(pid):
        time.sleep(0.05)
    assert not _alive(pid), "the job's process is still running after DELETE"
    assert client.get(f"/v1/jobs/{job_id}").status_code == 404
    time.sleep(0.3)  # let the executor thread record the outcome of the killed process
    assert not client.app.state.ctx.store.job_dir(job_id).exists()


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a killed child stays a zombie until the pool reaps it
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[1][0] != "Z"
    except FileNotFoundError:
        return False


def test_symmetry_is_reported_and_enforced_in_the_quad_mesh(client):
    from meshes import mirror_blob

    mesh = obj_bytes(*mirror_blob(subdivisions=3, remesh_faces=1500))
    r = post_mesh(client, "/v1/jobs", mesh, query="method=curvature&target_faces=600&symmetry=auto")
    job = wait_for_job(client.get, r.json()["id"])
    assert job["status"] == "succeeded", job["error"]
    assert job["params"]["symmetry"] == "auto"
    outcome, quality = job["report"]["symmetry"], job["quality"]["symmetry"]
    assert outcome["enforced"] and outcome["reason"] is None and abs(abs(outcome["plane"]["normal"][0]) - 1) < 1e-3
    assert quality["mirrored_vertex_fraction"] == 1.0 and quality["matching_valence_fraction"] == 1.0
    assert "symmetry" in job["timings"]
    small = obj_bytes(*mirror_blob(subdivisions=3, remesh_faces=800))  # under these tests' sync limit of 1000 faces
    r = post_mesh(client, "/v1/quadmesh", small, query="method=curvature&target_faces=300&symmetry=none")
    assert r.status_code == 200 and r.headers["x-quadfield-symmetry"] == "none"
    r = post_mesh(client, "/v1/quadmesh", small, query="method=curvature&target_faces=300")
    assert r.status_code == 200 and r.headers["x-quadfield-symmetry"].startswith("plane "), r.headers


def test_an_unknown_symmetry_is_a_422(client):
    r = post_mesh(client, "/v1/quadmesh", small_torus(), query="method=curvature&symmetry=mirror")
    assert r.status_code == 422 and r.json()["error"] == "invalid_parameter" and "symmetry" in r.json()["detail"], r.text
