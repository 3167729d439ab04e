"""The viewer's server side: GET / (built page or build instructions), /assets/*, and GET /v1/jobs/{id}/input."""
from __future__ import annotations

import re
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from meshes import torus
from service_helpers import make_settings
from service_inputs import obj_bytes

from core.mesh import load
from service import routes_viewer
from service.app import create_app


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(make_settings(tmp_path_factory.mktemp("viewer")))
    with TestClient(app) as c:
        yield c


def write_build(directory, script="console.log('quadfield');"):
    (directory / "assets").mkdir(parents=True)
    (directory / "assets" / "index-abc123.js").write_text(script)
    (directory / "index.html").write_text('<!doctype html><canvas id="canvas"></canvas><script type="module" src="/assets/index-abc123.js"></script>')


def test_index_without_build_explains_how_to_build(client, tmp_path, monkeypatch):
    monkeypatch.setattr(routes_viewer, "STATIC_DIR", tmp_path / "missing")
    r = client.get("/")
    assert r.status_code == 503
    assert r.headers["content-type"].startswith("text/html")
    assert "make viewer" in r.text and "/docs" in r.text


def test_index_and_assets_from_the_build(client, tmp_path, monkeypatch):
    write_build(tmp_path)
    monkeypatch.setattr(routes_viewer, "STATIC_DIR", tmp_path)
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert 'id="canvas"' in r.text
    asset = client.get("/assets/index-abc123.js")
    assert asset.status_code == 200
    assert asset.headers["content-type"].startswith("text/javascript")
    assert asset.text == "console.log('quadfield');"
    assert "immutable" in asset.headers["cache-control"]


@pytest.mark.parametrize("name", ["nope.js", "..%2Findex.html", "index.html", "x.exe"])
def test_unknown_or_unsafe_assets_are_404_json(client, tmp_path, monkeypatch, name):
    write_build(tmp_path)
    monkeypatch.setattr(routes_viewer, "STATIC_DIR", tmp_path)
    r = client.get(f"/assets/{name}")
    assert r.status_code == 404
    assert r.json()["detail"]


def test_built_viewer_references_only_served_assets(client):
    """When `make viewer` has run, every script and stylesheet the page names is served."""
    page = routes_viewer.STATIC_DIR / "index.html"
    if not page.is_file():
        pytest.skip("viewer not built (make viewer)")
    html = client.get("/").text
    refs = re.findall(r'(?:src|href)="(/assets/[^"]+)"', html)
    assert any(ref.endswith(".js") for ref in refs) and any(ref.endswith(".css") for ref in refs)
    for ref in refs:
        assert client.get(ref).status_code == 200, ref


def test_job_input_is_the_validated_mesh_in_server_face_order(client):
    V, F = torus(12, 6, quads=False)
    # a duplicated vertex and a degenerate face: the server merges and drops them, the /input OBJ shows the result
    V = np.vstack([V, V[:1]])
    F = np.vstack([F, [[0, 1, len(V) - 1]]])
    content = obj_bytes(V, F)
    r = client.post("/v1/jobs?method=curvature", files={"file": ("m.obj", content)})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    deadline = time.monotonic() + 60
    while (text := client.get(f"/v1/jobs/{job_id}/input")).status_code == 409 and time.monotonic() < deadline:
        assert text.json()["error"] == "job_not_finished"  # the worker has not read the upload yet
        time.sleep(0.05)
    assert text.status_code == 200 and text.headers["content-type"].startswith("model/obj")
    verts = np.array([[float(x) for x in line.split()[1:4]] for line in text.text.splitlines() if line.startswith("v ")])
    faces = np.array([[int(x) - 1 for x in line.split()[1:]] for line in text.text.splitlines() if line.startswith("f ")])
    expected = load(content, "obj")
    assert len(faces) == expected.num_faces == len(F) - 1
    np.testing.assert_array_equal(faces, expected.faces)
    np.testing.assert_allclose(verts, expected.vertices, rtol=0, atol=1e-7)
    assert client.delete(f"/v1/jobs/{job_id}").status_code == 204  # the quad mesh is not needed here


def test_input_of_unknown_job_is_404(client):
    r = client.get("/v1/jobs/0123456789abcdef/input")
    assert r.status_code == 404
    assert r.json()["error"] == "job_not_found"


def test_the_input_mesh_is_never_seen_half_written(tmp_path, monkeypatch):
    """A reader polling for the input while the worker writes it finds no file or the whole file."""
    from service.pipeline import INPUT_FILE, read_input_mesh, write_input_mesh

    V, F = torus(12, 6, quads=False)
    seen_partial = []
    real_savez = np.savez

    def slow_savez(file, **arrays):
        real_savez(file, **arrays)
        seen_partial.append(read_input_mesh(tmp_path))  # what a reader finds at that moment: nothing yet

    monkeypatch.setattr(np, "savez", slow_savez)
    write_input_mesh(tmp_path / INPUT_FILE, V, F)
    assert seen_partial == [None]
    vertices, faces = read_input_mesh(tmp_path)
    np.testing.assert_array_equal(faces, F)
    assert [p.name for p in tmp_path.iterdir()] == [INPUT_FILE]
