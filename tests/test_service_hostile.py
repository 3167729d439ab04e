"""Hostile and careless requests: each gets its 4xx code and a sentence, never a 500 or a silent default."""
from __future__ import annotations

import asyncio
import json
import re
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from meshes import cube, torus
from service_helpers import error_of, make_settings, wait_for_job
from service_inputs import obj_bytes, small_torus

from service.app import create_app
from service.errors import ERROR_CODES
from service.middleware import SyncAdmission

REPO = Path(__file__).resolve().parents[1]
LIBRARY_WORDS = ("NoneType", "subscriptable", "reshape", "Traceback", "numpy", "object has no attribute")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(make_settings(tmp_path_factory.mktemp("hostile")))) as c:
        yield c


@pytest.fixture(scope="module")
def torus_field(client) -> dict:
    r = client.post("/v1/fields?method=curvature", files={"file": ("t.obj", small_torus())})
    assert r.status_code == 200
    return r.json()


def assert_refused(client, response, status: int, code: str) -> str:
    got_status, got_code, detail = error_of(client, response)
    assert (got_status, got_code) == (status, code), detail
    assert len(detail) > 20 and not any(word in detail for word in LIBRARY_WORDS), detail
    return detail


def _with(field: dict, **changes) -> bytes:
    return json.dumps({**field, **changes}).encode()


FIELD_CASES = {
    "num_faces_text": lambda f: _with(f, num_faces="abc"),
    "num_faces_null": lambda f: _with(f, num_faces=None),
    "num_faces_list": lambda f: _with(f, num_faces=[1]),
    "num_faces_float": lambda f: _with(f, num_faces=256.0),
    "num_faces_overflow": lambda f: json.dumps(f).replace('"num_faces": 256', '"num_faces": 1e999').encode(),
    "nested_deep": lambda f: b"[" * 100_000 + b"]" * 100_000,
    "singularities_text": lambda f: _with(f, singularities="oops"),
    "singularities_bad_record": lambda f: _with(f, singularities=[{"vertex": "a", "index": 0.25}]),
    "singularities_vertex_outside": lambda f: _with(f, singularities=[{"vertex": 10**9, "index": 0.25}]),
    "singularities_vertex_beyond_int64": lambda f: _with(f, singularities=[{"vertex": 2**70, "index": 0.25}]),
    "singularities_index_nan": lambda f: json.dumps({**f, "singularities": [{"vertex": 0, "index": float("nan")}]}).encode(),
    "u_parallel_v": lambda f: _with(f, v=f["u"]),
    "u_missing": lambda f: json.dumps({k: v for k, v in f.items() if k != "u"}).encode(),
    "u_strings": lambda f: _with(f, u=[["a", "b", "c"]] * 256),
    "u_ragged": lambda f: _with(f, u=[[1, 0, 0]] * 255 + [[1, 0]]),
    "u_nan": lambda f: json.dumps(f).replace(str(f["u"][0][0]), "NaN", 1).encode(),
    "not_an_object": lambda f: b"[1, 2, 3]",
    "not_utf8": lambda f: b"\xff\xfe{}",
}


@pytest.mark.parametrize("endpoint", ["/v1/quadmesh", "/v1/jobs"])
@pytest.mark.parametrize("case", sorted(FIELD_CASES))
def test_a_broken_field_is_invalid_field(client, torus_field, endpoint, case):
    r = client.post(f"{endpoint}?method=curvature", files={"file": ("t.obj", small_torus()),
                                                           "field": ("f.json", FIELD_CASES[case](torus_field))})
    assert_refused(client, r, 422, "invalid_field")


@pytest.mark.parametrize("endpoint", ["/v1/quadmesh", "/v1/jobs"])
@pytest.mark.parametrize("query", ["scale=1e308", "scale=1e-300", "scale=inf", "scale=1&target_faces=10"])
def test_absurd_scales_are_invalid_parameter(client, endpoint, query):
    r = client.post(f"{endpoint}?method=curvature&{query}", files={"file": ("t.obj", small_torus())})
    assert_refused(client, r, 422, "invalid_parameter")


@pytest.mark.parametrize("query", ["format=glb", "format=xyz", "metod=curvature", "target=10"])
def test_unknown_query_parameters_are_refused_not_ignored(client, query):
    r = client.post(f"/v1/jobs?method=curvature&{query}", files={"file": ("t.obj", small_torus())})
    detail = assert_refused(client, r, 422, "invalid_parameter")
    assert query.split("=")[0] in detail


@pytest.mark.parametrize("endpoint", ["/v1/quadmesh", "/v1/fields", "/v1/jobs"])
def test_a_query_parameter_given_twice_is_refused(client, endpoint):
    r = client.post(f"{endpoint}?method=curvature&method=learned", files={"file": ("t.obj", small_torus())})
    detail = assert_refused(client, r, 422, "invalid_request")
    assert "'method'" in detail


def test_an_unknown_job_id_is_not_echoed_whole(client):
    r = client.get("/v1/jobs/" + "a" * 60_000)
    detail = assert_refused(client, r, 404, "job_not_found")
    assert len(detail) < 200


def test_parallel_up_and_forward_are_refused_before_a_job_is_made(client):
    r = client.post("/v1/jobs?method=curvature&up=1,0,0&forward=2,0,0", files={"file": ("t.obj", small_torus())})
    detail = assert_refused(client, r, 422, "invalid_parameter")
    assert "parallel" in detail


def test_the_job_result_takes_the_output_format(client):
    job = wait_for_job(client.get, client.post("/v1/jobs?method=curvature", files={"file": ("t.obj", small_torus())}).json()["id"])
    assert job["status"] == "succeeded"
    assert client.get(f"/v1/jobs/{job['id']}/quadmesh?format=glb").content[:4] == b"glTF"
    assert_refused(client, client.get(f"/v1/jobs/{job['id']}/quadmesh?fmt=glb"), 422, "invalid_parameter")


def test_repeated_or_unknown_form_parts_are_refused(client):
    two_files = [("file", ("a.obj", small_torus())), ("file", ("b.obj", small_torus()))]
    for path in ("/v1/quadmesh", "/v1/fields", "/v1/jobs"):
        assert "2 times" in assert_refused(client, client.post(f"{path}?method=curvature", files=two_files), 422, "invalid_request")
    r = client.post("/v1/jobs?method=curvature", files={"file": ("a.obj", small_torus()), "mesh": ("b.obj", b"x")})
    assert_refused(client, r, 422, "invalid_request")


def test_the_format_field_never_contradicts_the_file_name(client):
    r = client.post("/v1/fields?method=curvature", files={"file": ("t.obj", small_torus())}, data={"format": "ply"})
    assert_refused(client, r, 422, "invalid_parameter")
    r = client.post("/v1/fields?method=curvature", files={"file": ("t.obj", small_torus())}, data={"format": "obj"})
    assert r.status_code == 200


def test_a_chunked_body_past_the_limit_is_413(client):
    """(How much of the body a real server reads before it answers is measured over a socket in test_service_e2e.)"""
    def body():
        yield b'--b\r\nContent-Disposition: form-data; name="file"; filename="m.obj"\r\n\r\n'
        for _ in range(8):  # 8 MiB offered to a 1 MB limit
            yield b"#" * (1024 * 1024)

    r = client.post("/v1/quadmesh?method=curvature", content=body(), headers={"content-type": "multipart/form-data; boundary=b"})
    assert r.request.headers.get("content-length") is None  # chunked: only counting the stream can stop it
    assert_refused(client, r, 413, "upload_too_large")


def test_a_full_synchronous_queue_answers_503_with_retry_after_at_once():
    """The admission counts requests before their bodies are read; the one past capacity gets 503."""
    release = asyncio.Event()
    inside = 0

    async def slow_app(scope, receive, send):
        nonlocal inside
        inside += 1
        await release.wait()
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    admission = SyncAdmission(slow_app, capacity=2, retry_after_s=5)

    async def call(path: str):
        sent = []

        async def receive():
            return {"type": "http.request", "body": b"", "more_body": False}

        async def send(message):
            sent.append(message)

        await admission({"type": "http", "method": "POST", "path": path, "headers": []}, receive, send)
        return sent

    async def scenario():
        held = [asyncio.create_task(call("/v1/quadmesh")) for _ in range(2)]
        await asyncio.sleep(0.01)
        refused = await asyncio.wait_for(call("/v1/fields"), timeout=1)
        other = asyncio.create_task(call("/v1/jobs"))  # the job API is not a synchronous endpoint
        await asyncio.sleep(0.01)
        release.set()
        return refused, await asyncio.gather(*held, other)

    refused, passed = asyncio.run(scenario())
    start = refused[0]
    assert start["status"] == 503 and (b"retry-after", b"5") in start["headers"]
    assert json.loads(refused[1]["body"])["error"] == "busy"
    assert [p[0]["status"] for p in passed] == [200, 200, 200] and inside == 3
    assert admission.inside == 0


def test_a_full_job_queue_is_503_busy(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, max_queued_jobs=1, workers=1))) as c:
        c.app.state.ctx.store.create("waiting", {}, "local")  # one job already waits
        r = c.post("/v1/jobs?method=curvature", files={"file": ("t.obj", small_torus())})
        assert_refused(c, r, 503, "busy")
        assert int(r.headers["retry-after"]) > 0


def test_api_keys_guard_every_route_but_healthz_and_jobs_belong_to_their_key(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, api_keys="k1, k2"))) as c:
        assert c.get("/healthz").status_code == 200
        for method, path in (("get", "/v1/model"), ("get", "/readyz"), ("get", "/metrics"), ("post", "/v1/jobs"), ("get", "/v1/jobs/x")):
            r = getattr(c, method)(path)
            assert r.status_code == 401 and r.json()["error"] == "unauthorized" and r.headers["www-authenticate"] == "Bearer"
        assert c.get("/v1/model", headers={"Authorization": "Bearer nope"}).status_code == 401
        assert c.get("/v1/model", headers={"Authorization": "Bearer k1"}).status_code == 200
        assert c.get("/v1/model", headers={"X-API-Key": "k2"}).status_code == 200
        k1, k2 = {"Authorization": "Bearer k1"}, {"X-API-Key": "k2"}
        job_id = c.post("/v1/jobs?method=curvature", files={"file": ("t.obj", small_torus())}, headers=k1).json()["id"]
        assert wait_for_job(lambda path: c.get(path, headers=k1), job_id)["status"] == "succeeded"
        for method in ("get", "delete"):
            r = getattr(c, method)(f"/v1/jobs/{job_id}", headers=k2)
            assert r.status_code == 404 and r.json()["error"] == "job_not_found"
        assert c.get(f"/v1/jobs/{job_id}/quadmesh", headers=k2).status_code == 404
        assert c.delete(f"/v1/jobs/{job_id}", headers=k1).status_code == 204


def test_cors_is_off_by_default_and_follows_the_allow_list(tmp_path, client):
    preflight = {"Origin": "https://a.example", "Access-Control-Request-Method": "POST"}
    assert "access-control-allow-origin" not in client.options("/v1/jobs", headers=preflight).headers
    with TestClient(create_app(make_settings(tmp_path, cors_origins="https://a.example"))) as c:
        assert c.options("/v1/jobs", headers=preflight).headers["access-control-allow-origin"] == "https://a.example"
        other = c.options("/v1/jobs", headers={**preflight, "Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in other.headers


def test_responses_name_no_server_paths_nor_worker_pids(client):
    text = client.get("/v1/model").text + client.get("/readyz").text
    assert str(REPO) not in text and "/tmp" not in text
    job = wait_for_job(client.get, client.post("/v1/jobs?method=curvature", files={"file": ("t.obj", small_torus())}).json()["id"])
    assert job["worker"] == {"backend": "local"}


def test_docs_are_served_without_a_cdn(client):
    page = client.get("/docs").text
    assert "cdn." not in page and "/docs-assets/swagger-ui-bundle.js" in page
    assert client.get("/docs-assets/swagger-ui-bundle.js").status_code == 200


def test_a_one_piece_body_gives_a_one_piece_quad_mesh(client):
    V, F = torus(48, 24, quads=False)
    r = client.post("/v1/jobs?method=curvature&target_faces=60", files={"file": ("t.obj", obj_bytes(V, F))})
    job = wait_for_job(client.get, r.json()["id"])
    assert job["status"] == "succeeded", job
    assert job["quality"]["topology"]["components"] == 1
    assert job["report"]["quadrangulation"]["checks"]["fragments"]["input_components"] == 1


def test_fragments_are_dropped_but_real_second_pieces_are_kept():
    from core.quadrangulate.fragments import drop_fragments

    V, Q = cube(6, quads=True)  # 216 quads
    Vs, Qs = cube(1, quads=True)  # 6 quads: a fragment when it sits on the same input piece
    quads = np.vstack([Q, Qs + len(V)])
    tri_faces = np.array([[0, 1, 2], [3, 4, 5]])
    on_one_piece = np.zeros(len(V) + len(Vs), np.int64)
    keep, report = drop_fragments(tri_faces[:1], 3, quads, on_one_piece)
    assert keep[:len(Q)].all() and not keep[len(Q):].any()
    assert (report.input_components, report.output_components, report.fragments_removed, report.fragment_quads_removed) == (1, 1, 1, 6)
    on_two_pieces = np.concatenate([np.zeros(len(V), np.int64), np.ones(len(Vs), np.int64)])
    keep, report = drop_fragments(tri_faces, 6, quads, on_two_pieces)
    assert keep.all() and (report.input_components, report.output_components, report.fragments_removed) == (2, 2, 0)


def test_the_error_table_in_the_docs_is_the_code_registry():
    text = (REPO / "docs" / "service.md").read_text()
    section = text[text.index("## Errors"):]
    section = section[:section.index("\n## ", 4)]
    rows = dict(re.findall(r"^\| `([a-z_]+)` \| (\d{3}) \|", section, re.M))
    assert {code: int(status) for code, status in rows.items()} == {code: status for code, (status, _) in ERROR_CODES.items()}


def test_every_code_the_service_can_send_is_in_the_registry():
    """Codes raised in service/ and on the pipeline's path through core/ (CLI- and training-only ones excepted)."""
    cli_only = {"checkpoint_not_found", "invalid_checkpoint", "not_quads", "empty_result", "bad_shape", "bad_uv",
                "not_finite", "not_oriented", "not_found", "bad_sample", "dataset_mismatch", "makehuman_missing", "makehuman_invalid"}
    # caught by core.pipeline, which then makes the asymmetric quad mesh: never sent
    internal = {"symmetry_failed", "no_symmetric_half"}
    raised = set()
    for path in [*(REPO / "service").glob("*.py"), *(REPO / "core").rglob("*.py")]:
        source = path.read_text()
        raised |= set(re.findall(r'MeshError\(\s*"([a-z_]+)"', source))
        raised |= set(re.findall(r'ApiError\(\s*\d{3},\s*"([a-z_]+)"', source))
        raised |= set(re.findall(r'code="([a-z_]+)"', source))
        raised |= set(re.findall(r'send_error\(\s*send,\s*\d{3},\s*"([a-z_]+)"', source))
    assert raised - cli_only - internal - set(ERROR_CODES) == set()


def test_one_worker_pool_serves_synchronous_requests_and_jobs(client):
    ctx = client.app.state.ctx
    assert ctx.jobs.executor.pool is ctx.pool and ctx.pool.size == ctx.settings.workers


def test_the_api_process_never_parses_a_mesh(client, monkeypatch):
    """The API sniffs and stores; only the worker process calls the parser."""
    import core.mesh.loading

    def refuse(*args, **kwargs):
        raise AssertionError("the API process parsed an upload")

    monkeypatch.setattr(core.mesh.loading, "_parse", refuse)  # every load() in this process goes through it
    r = client.post("/v1/quadmesh?method=curvature", files={"file": ("t.obj", small_torus())})
    assert r.status_code == 200  # the worker, a process of its own, parsed it
    job = wait_for_job(client.get, client.post("/v1/jobs?method=curvature", files={"file": ("t.obj", small_torus())}).json()["id"])
    assert job["status"] == "succeeded"


def test_the_job_schema_types_the_quality_and_the_report(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    assert {"QualityReport", "Topology", "Hausdorff", "JobReport", "InputReport"} <= set(schemas)
    assert set(schemas["Topology"]["properties"]) >= {"closed", "manifold_edges", "components", "euler_characteristic"}
