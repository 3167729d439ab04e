"""The Blender add-on (clients/blender/): its zip, its bpy-free logic against a live `quadfield serve`, and the
add-on inside real Blender when a bpy interpreter is there (``make test-blender``; skipped otherwise).

The bpy-free modules are imported from the built add-on package itself (``quadfield_blender``, extracted from
the zip), so these tests run what Blender runs, client copy included.
"""
from __future__ import annotations

import ast
import json
import math
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from meshes import cube, grid, torus
from service_server import live_server

from core.mesh import load
from core.mesh.quadmesh import irregular_vertices as core_irregular_vertices

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "clients"))

import build_blender_addon  # noqa: E402

BPY_FREE = ("meshdata", "request", "runner")
KEY = "k1"


@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory) -> Path:
    return build_blender_addon.build(tmp_path_factory.mktemp("addon") / "quadfield_blender.zip")


@pytest.fixture(scope="module")
def addon(addon_zip, tmp_path_factory):
    """The built package, importable: ``addon.meshdata``, ``addon.request``, ``addon.runner``, ``addon.client``."""
    root = tmp_path_factory.mktemp("addon-package")
    with zipfile.ZipFile(addon_zip) as archive:
        archive.extractall(root)
    sys.path.insert(0, str(root))
    try:
        import quadfield_blender.meshdata as meshdata
        import quadfield_blender.quadfield_client as client
        import quadfield_blender.request as request
        import quadfield_blender.runner as runner
    finally:
        sys.path.remove(str(root))

    class Package:
        pass

    package = Package()
    package.meshdata, package.request, package.runner, package.client = meshdata, request, runner, client
    return package


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("blender-addon"), QUADFIELD_API_KEYS=KEY) as (url, _):
        yield url


def as_lists(V, F) -> tuple[list, list]:
    return [tuple(map(float, v)) for v in V], [tuple(map(int, f)) for f in F]


# --- the zip ---------------------------------------------------------------------------------------------------


def test_the_zip_is_one_package_with_bl_info_and_the_clients_copy(addon_zip):
    with zipfile.ZipFile(addon_zip) as archive:
        names = set(archive.namelist())
        init = archive.read("quadfield_blender/__init__.py").decode()
        client = archive.read("quadfield_blender/quadfield_client.py")
    assert {f"quadfield_blender/{m}.py" for m in (*BPY_FREE, "__init__", "addon", "operators", "panel")} <= names
    assert all(name.startswith("quadfield_blender/") for name in names)
    assert client == (REPO / "clients" / "quadfield_client.py").read_bytes()
    info = build_blender_addon.bl_info(init)
    assert tuple(info["blender"]) >= (3, 4, 0) and info["name"] == "Quadfield" and info["category"] == "Mesh"
    assert len(info["version"]) == 3
    # Blender lists an add-on by parsing __init__.py; importing it must not need bpy (register() imports it)
    assert not [n for n in ast.parse(init).body if isinstance(n, (ast.Import, ast.ImportFrom))]


def test_the_zip_is_reproducible(tmp_path):
    first = build_blender_addon.build(tmp_path / "a.zip").read_bytes()
    assert build_blender_addon.build(tmp_path / "b.zip").read_bytes() == first


@pytest.mark.parametrize("module", [*BPY_FREE, "../quadfield_client"])
def test_the_logic_imports_nothing_beyond_the_standard_library(module):
    tree = ast.parse((REPO / "clients" / "blender" / f"{module}.py").read_text())
    absolute = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    absolute |= {n.module.split(".")[0] for n in ast.walk(tree)
                 if isinstance(n, ast.ImportFrom) and n.module and n.level == 0}
    assert absolute - {"__future__"} <= set(sys.stdlib_module_names)


# --- the bpy-free logic, offline -------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["ply", "obj"])
def test_upload_files_read_back_as_the_same_triangles_in_the_services_loader(addon, fmt):
    V, F = torus(12, 6)
    V = V + [3.0, -1.0, 0.5]
    name, data = addon.meshdata.mesh_file(*as_lists(V, F), fmt)
    mesh = load(data, name.rsplit(".", 1)[1])
    assert len(mesh.faces) == len(F) and len(mesh.vertices) == len(V)
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(V, axis=0), atol=1e-6)


def test_parse_obj_reads_polygons_texture_refs_and_negative_indices(addon):
    text = "# x\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 4/1\nf -4 -2 -1\n"
    vertices, faces = addon.meshdata.parse_obj(text.encode())
    assert vertices[2] == (1.0, 1.0, 0.0) and faces == [(0, 1, 2, 3), (0, 2, 3)]


@pytest.mark.parametrize("shape", ["cube", "grid", "torus"])
def test_irregular_vertices_follow_the_quality_reports_rule(addon, shape):
    V, Q = {"cube": cube(4), "grid": grid(5, 4), "torus": torus(8, 6, quads=True)}[shape]
    quads = [tuple(map(int, q)) for q in Q]
    expected = sorted(int(i) for ids in core_irregular_vertices(np.asarray(Q), len(V)).values() for i in ids)
    assert addon.meshdata.irregular_vertices(quads) == expected
    assert len(expected) == {"cube": 8, "grid": 0, "torus": 0}[shape]


def test_face_frames_take_the_nearest_input_triangles_frame(addon):
    rng = np.random.default_rng(0)
    V, F = torus(16, 8)
    centroids = V[F].mean(axis=1)
    u = rng.normal(size=(len(F), 3))
    v = rng.normal(size=(len(F), 3))
    queries = centroids[rng.choice(len(F), 40)] + rng.normal(scale=0.05, size=(40, 3))
    quad_vertices = [tuple(q) for q in queries]
    points = [(i,) * 4 for i in range(len(queries))]  # one degenerate "quad" per query point
    fu, fv = addon.meshdata.face_frames(quad_vertices, points, *as_lists(V, F), u.tolist(), v.tolist())
    nearest = np.linalg.norm(centroids[None] - queries[:, None], axis=2).argmin(axis=1)
    np.testing.assert_allclose(fu, u[nearest])
    np.testing.assert_allclose(fv, v[nearest])
    with pytest.raises(ValueError, match="frames"):
        addon.meshdata.face_frames(quad_vertices, points, *as_lists(V, F), u[:-1].tolist(), v.tolist())


def test_job_params_carry_blenders_axes_and_refuse_what_cannot_be_asked(addon):
    params = addon.request.job_params("learned")
    assert params == {"method": "learned", "target_faces": None, "up": (0, 0, 1), "forward": (0, -1, 0), "symmetry": "auto"}
    assert addon.request.job_params("curvature", 500, "Y", "Z")["target_faces"] == 500
    assert addon.request.job_params("curvature", 0, "Z", "-Y", "x")["symmetry"] == "x"
    for bad in (("quads", 0, "Z", "-Y"), ("learned", -1, "Z", "-Y"), ("learned", 0, "Z", "-Z"), ("learned", 0, "W", "Y"),
                ("learned", 0, "Z", "-Y", "mirror")):
        with pytest.raises(ValueError):
            addon.request.job_params(*bad)


def test_the_panels_defaults_are_the_local_service_and_blenders_axes():
    properties = (REPO / "clients" / "blender" / "properties.py").read_text()
    assert 'default="http://127.0.0.1:8000"' in properties  # quadfield serve / make run listen there
    assert "default=DEFAULT_UP" in properties and "default=DEFAULT_FORWARD" in properties


# --- the bpy-free logic against a live service ----------------------------------------------------------------

def world_torus() -> tuple[list, list]:
    V, F = torus(16, 8)
    return as_lists(V * 1.5 + [3.0, -1.0, 0.5], F)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["ply", "obj"])
def test_a_job_gives_quads_the_reports_counts_and_world_space_positions(addon, server, fmt):
    vertices, triangles = world_torus()
    client = addon.client.Client(server, api_key=KEY)
    params = addon.request.job_params("curvature", 100)
    result = addon.runner.JobRunner(client, vertices, triangles, params, upload_format=fmt).run()
    quality = result.job["quality"]
    assert {len(f) for f in result.faces} == {4}
    assert len(result.faces) == quality["faces"] and len(result.vertices) == quality["vertices"]
    assert len(result.irregular) == quality["irregular_vertices"]["total"]
    assert result.job["params"]["up"] == [0, 0, 1] and result.job["params"]["forward"] == [0, -1, 0]
    low, high = np.min(vertices, axis=0), np.max(vertices, axis=0)
    slack = 0.05 * np.linalg.norm(high - low)
    assert (np.min(result.vertices, axis=0) > low - slack).all() and (np.max(result.vertices, axis=0) < high + slack).all()
    assert result.frame_u is None


@pytest.mark.slow
def test_the_frame_field_comes_per_quad_in_the_background_thread(addon, server):
    vertices, triangles = world_torus()
    client = addon.client.Client(server, api_key=KEY)
    runner = addon.runner.JobRunner(client, vertices, triangles, addon.request.job_params("curvature", 100),
                                    with_field=True)
    runner.start()
    seen = []
    deadline = time.monotonic() + 120
    while not (state := runner.state()).done and time.monotonic() < deadline:
        seen.append((state.stage, state.progress))
        time.sleep(0.02)
    assert state.error is None, state.error
    result = state.result
    assert len(result.frame_u) == len(result.frame_v) == len(result.faces)
    lengths = [math.hypot(*u) for u in result.frame_u]
    assert min(lengths) > 0
    progress = [p for _, p in seen]
    assert progress == sorted(progress) and state.stage == "done" and state.text.endswith("100 %")


@pytest.mark.slow
def test_errors_carry_the_services_code_and_sentence(addon, server):
    vertices, triangles = world_torus()
    QuadfieldError = addon.client.QuadfieldError
    client = addon.client.Client(server, api_key=KEY)
    with pytest.raises(QuadfieldError) as err:  # the test server has no checkpoint
        addon.runner.JobRunner(client, vertices, triangles, addon.request.job_params("learned")).run()
    assert err.value.code == "model_unavailable" and "method=curvature" in err.value.detail
    with pytest.raises(QuadfieldError) as err:
        addon.runner.JobRunner(addon.client.Client(server, api_key="wrong"), vertices, triangles,
                               addon.request.job_params("curvature")).run()
    assert err.value.code == "unauthorized"
    broken = addon.runner.JobRunner(client, vertices, [(0, 1, 10_000)], addon.request.job_params("curvature"))
    broken.start()
    broken.join(120)
    state = broken.state()
    assert state.done and state.error.code == "bad_index" and "do not exist" in state.error.detail


@pytest.mark.slow
def test_cancel_stops_the_wait_and_deletes_the_job(addon, server):
    vertices, triangles = as_lists(*torus(48, 24))
    client = addon.client.Client(server, api_key=KEY)
    runner = addon.runner.JobRunner(client, vertices, triangles, addon.request.job_params("curvature"))
    runner.start()
    deadline = time.monotonic() + 60
    while runner.state().job_id is None and time.monotonic() < deadline:
        time.sleep(0.005)
    runner.cancel()
    runner.join(60)
    state = runner.state()
    assert state.done and state.error.code == "cancelled"
    with pytest.raises(addon.client.QuadfieldError) as err:
        client.job(state.job_id)
    assert err.value.code == "job_not_found"


# --- inside Blender ---------------------------------------------------------------------------------------------


def blender_command() -> list[str] | None:
    """How to run a script in Blender: QUADFIELD_BPY_PYTHON (a Python with bpy), build/bpy-venv, or `blender`."""
    # absolute, not resolved: a venv's python is a link to the base interpreter, which has no bpy
    python = os.path.abspath(os.environ.get("QUADFIELD_BPY_PYTHON") or REPO / "build" / "bpy-venv" / "bin" / "python")
    if Path(python).is_file():
        probe = subprocess.run([python, "-c", "import bpy"], capture_output=True, timeout=120)
        if probe.returncode == 0:
            return [python, str(REPO / "clients" / "blender_check.py")]
    blender = os.environ.get("QUADFIELD_BLENDER") or shutil.which("blender")
    if blender:
        return [blender, "-b", "--factory-startup", "--python-exit-code", "1",
                "--python", str(REPO / "clients" / "blender_check.py"), "--"]
    return None


@pytest.fixture(scope="module")
def blender():
    command = blender_command()
    if command is None:
        pytest.skip("no bpy: `make test-blender` installs bpy from PyPI in build/bpy-venv (or set QUADFIELD_BPY_PYTHON)")
    return command


def run_in_blender(command, addon_zip, server, tmp_path, *args) -> dict:
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"), BLENDER_USER_CONFIG=str(tmp_path / "config"))
    out = subprocess.run([*command, "--zip", str(addon_zip), "--url", server, "--key", KEY, *args],
                         capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    lines = [line for line in out.stdout.splitlines() if line.startswith("QUADFIELD_CHECK ")]
    assert out.returncode == 0 and lines, out.stdout[-3000:] + out.stderr[-3000:]
    return json.loads(lines[-1].split(" ", 1)[1])


@pytest.mark.slow
def test_the_addon_in_blender_adds_a_quad_object_where_the_source_is(blender, addon_zip, server, tmp_path):
    import httpx

    report = run_in_blender(blender, addon_zip, server, tmp_path, "--target", "400", "--frame-field")
    result = report["result"]
    assert "error" not in result, result
    assert result["name"] == report["source"] + "_quads" and result["active"] == result["name"]
    assert result["polygon_sizes"] == [4] and result["closed_manifold"]
    assert result["matrix_equal"]
    (slo, shi), (qlo, qhi) = np.asarray(report["source_box"]), np.asarray(result["box"])
    diagonal = np.linalg.norm(shi - slo)
    assert np.abs(qlo - slo).max() < 0.03 * diagonal and np.abs(qhi - shi).max() < 0.03 * diagonal
    job = httpx.get(f"{server}/v1/jobs/{result['job']}", headers={"X-API-Key": KEY}).json()
    assert result["vertices"] == job["quality"]["vertices"] and result["polygons"] == job["quality"]["faces"]
    assert result["vertex_groups"] == ["irregular"]
    assert result["irregular"] == job["quality"]["irregular_vertices"]["total"] > 0
    assert result["attributes"] == {"frame_u": ["FLOAT_VECTOR", "FACE"], "frame_v": ["FLOAT_VECTOR", "FACE"]}


@pytest.mark.slow
def test_the_addon_in_blender_reports_the_services_error(blender, addon_zip, server, tmp_path):
    result = run_in_blender(blender, addon_zip, server, tmp_path, "--method", "learned")["result"]
    assert "[model_unavailable]" in result["error"] and "method=curvature works" in result["error"]
