"""Quadrangulation: parametrization contract, topology of the output, sizes, errors, CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from meshes import cube, grid, sphere, torus

from core.fields.curvature import curvature_field
from core.fields.frame_field import FrameField, save_json
from core.fields.gt import gt_field
from core.mesh import MeshError, edge_topology, validate
from core.mesh.quadmesh import irregular_vertices, topology_report, valences, write_obj
from core.mesh.remesh import isotropic_remesh
from core.quadrangulate import quadrangulate
from core.quadrangulate.energy import signed_uv_areas
from core.quadrangulate.jacobian import rotation_powers
from core.quadrangulate.parametrize import parametrize
from core.quadrangulate.rounding import repair_flips, solve_rounded
from core.quality.report import hausdorff


def _irregular_counts(result):
    return {k: len(v) for k, v in irregular_vertices(result.quads, len(result.vertices)).items()}


def _check_valid(mesh, result, closed=True, hausdorff_limit=0.01):
    topo = topology_report(result.quads, len(result.vertices))
    assert result.quads.shape[1] == 4 and len(result.quads) > 0
    assert topo["manifold_edges"] and topo["consistently_oriented"]
    assert topo["closed"] == closed
    q = result.quads
    assert (np.sort(q, axis=1)[:, 1:] != np.sort(q, axis=1)[:, :-1]).all(), "degenerate quad"
    h = hausdorff(mesh.vertices, mesh.faces, result.vertices, result.quads, samples=20000)
    assert h["quad_to_input"] <= hausdorff_limit
    return topo


@pytest.fixture(scope="module")
def torus_case():
    V, F = torus()
    _, Q = torus(quads=True)
    mesh = validate(V, F)
    return mesh, gt_field(mesh.vertices, mesh.faces, V, Q)


@pytest.fixture(scope="module")
def cube_case():
    """The triangulated cube, remeshed so that no triangle edge lies on the cube's grid lines."""
    Vq, Q = cube(8)
    mesh = validate(*isotropic_remesh(*cube(8, quads=False), 3000))
    return mesh, gt_field(mesh.vertices, mesh.faces, Vq, Q)


def test_torus_principal_field_gives_regular_closed_quads(torus_case):
    mesh, ff = torus_case
    result = quadrangulate(mesh, ff)
    topo = _check_valid(mesh, result)
    assert _irregular_counts(result) == {}
    assert topo["euler_characteristic"] == 0
    assert result.report["singularities"] == []
    assert result.report["flipped_triangles"] == 0
    # the field's lengths are the torus grid's edge lengths: 48 x 24 quads (the alignment-weighted
    # energy may trade one loop of quads around the torus for straighter iso-lines)
    assert abs(len(result.quads) - 48 * 24) <= 0.03 * 48 * 24


def test_torus_curvature_field_gives_regular_quads():
    mesh = validate(*torus())
    result = quadrangulate(mesh, curvature_field(mesh))
    topo = _check_valid(mesh, result)
    assert _irregular_counts(result) == {}
    assert topo["euler_characteristic"] == 0


def test_cube_gt_field_has_eight_valence_three_vertices(cube_case):
    mesh, ff = cube_case
    result = quadrangulate(mesh, ff)
    # 8×8 quads per side cut across the remesh's rounded cube edges: flat quads stay within 2%
    topo = _check_valid(mesh, result, hausdorff_limit=0.02)
    assert _irregular_counts(result) == {3: 8}
    assert topo["euler_characteristic"] == 2
    assert sorted(s["valence"] for s in result.report["singularities"]) == [3] * 8
    assert abs(len(result.quads) - 6 * 64) <= 0.05 * 6 * 64
    finer = quadrangulate(mesh, ff, scale=0.5)
    # half-size quads still chord the bevel the remesh cut along the cube's edges (1.05% measured)
    _check_valid(mesh, finer, hausdorff_limit=0.0125)
    assert _irregular_counts(finer) == {3: 8}


def test_sphere_curvature_field_keeps_the_fields_singularities():
    mesh = validate(*sphere(4))
    result = quadrangulate(mesh, curvature_field(mesh))
    topo = _check_valid(mesh, result)
    assert topo["euler_characteristic"] == 2
    want: dict[int, int] = {}
    for s in result.report["singularities"]:
        want[s["valence"]] = want.get(s["valence"], 0) + 1
    assert _irregular_counts(result) == want
    assert sum((4 - k) * n for k, n in want.items()) == 8  # Σ index = χ = 2


def test_grid_with_boundary_gives_clean_boundary():
    Vq, Q = grid(10, 8)
    mesh = validate(*isotropic_remesh(*grid(10, 8, quads=False), 600))
    result = quadrangulate(mesh, gt_field(mesh.vertices, mesh.faces, Vq, Q))
    topo = _check_valid(mesh, result, closed=False)
    assert topo["euler_characteristic"] == 1
    assert topo["boundary_edges"] == 2 * (10 + 8)
    assert _irregular_counts(result) == {}
    val = valences(result.quads, len(result.vertices))
    assert (val == 2).sum() == 4  # the four corners


def test_open_cylinder_boundaries_lie_on_iso_lines():
    """An annulus: the cut must run from one boundary to the other, and both stay clean."""
    n, h = 32, 10
    i, j = np.meshgrid(np.arange(n), np.arange(h + 1), indexing="ij")
    V = np.stack([np.cos(2 * np.pi * i / n), np.sin(2 * np.pi * i / n), j * (2 * np.pi / n)], -1).reshape(-1, 3)
    idx = lambda a, b: (a % n) * (h + 1) + b
    a, b = np.meshgrid(np.arange(n), np.arange(h), indexing="ij")
    Q = np.stack([idx(a, b), idx(a + 1, b), idx(a + 1, b + 1), idx(a, b + 1)], -1).reshape(-1, 4)
    mesh = validate(*isotropic_remesh(V, np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]]), 1500))
    result = quadrangulate(mesh, gt_field(mesh.vertices, mesh.faces, V, Q))
    topo = _check_valid(mesh, result, closed=False)
    assert topo["euler_characteristic"] == 0
    assert topo["boundary_edges"] == 2 * n
    assert _irregular_counts(result) == {}
    assert len(result.quads) == n * h


def test_many_integer_unknowns_fall_back_to_rounding_at_once(cube_case, monkeypatch):
    import core.quadrangulate.rounding as rounding

    monkeypatch.setattr(rounding, "MAX_SCHUR_UNKNOWNS", 0)
    mesh, ff = cube_case
    result = quadrangulate(mesh, ff)
    assert result.report["parametrization"]["rounding"] == "all_at_once"
    _check_valid(mesh, result, hausdorff_limit=0.025)
    assert _irregular_counts(result) == {3: 8}


def test_parametrization_satisfies_the_extraction_contract(cube_case):
    mesh, ff = cube_case
    p = parametrize(mesh, ff)
    topo = edge_topology(mesh.faces)
    F, E, ef = mesh.faces, topo.edges, topo.edge_faces
    f, g = ef[p.edges, 0], ef[p.edges, 1]
    R = rotation_powers(p.r_combed)
    t = []
    for end in (0, 1):
        v = E[p.edges, end]
        uf = p.uv[f, np.argmax(F[f] == v[:, None], 1)]
        ug = p.uv[g, np.argmax(F[g] == v[:, None], 1)]
        t.append(ug - np.einsum("kij,kj->ki", R, uf))
    assert np.abs(t[0] - t[1]).max() < 1e-9  # one transition per edge
    assert np.abs(t[0] - np.rint(t[0])).max() < 1e-9  # integer translation
    corners = np.isin(F, p.singular)
    assert corners.any() and np.abs(p.uv[corners] - np.rint(p.uv[corners])).max() < 1e-9
    assert (signed_uv_areas(p.uv) > 0).mean() > 0.999
    assert sorted(p.index4.tolist()) == [1] * 8


def test_target_faces_and_scale_set_the_size(torus_case):
    mesh, ff = torus_case
    result = quadrangulate(mesh, ff, target_faces=300)
    assert 0.8 * 300 <= len(result.quads) <= 1.2 * 300
    coarse = quadrangulate(mesh, ff, scale=2.0)
    assert abs(len(coarse.quads) - 48 * 24 / 4) <= 0.1 * 48 * 24 / 4
    assert _irregular_counts(coarse) == {}
    own = quadrangulate(mesh, ff)
    # the report says which sizes made the quads, and how many they were expected to give
    assert result.report["sizes"]["from"] == "target_faces" and result.report["sizes"]["target_faces"] == 300
    assert coarse.report["sizes"]["from"] == "scale" and coarse.report["sizes"]["scale"] == 2.0
    assert own.report["sizes"]["from"] == "field" and own.report["sizes"]["scale"] == 1.0
    for r in (result, coarse, own):
        assert r.report["sizes"]["quads"] == len(r.quads)
        assert 0.7 * r.report["sizes"]["expected_quads"] <= len(r.quads) <= 1.3 * r.report["sizes"]["expected_quads"]


def test_several_components_are_each_quadrangulated(torus_case, cube_case):
    (tm, tf), (cm, cf) = torus_case, cube_case
    V = np.concatenate([tm.vertices, cm.vertices + [5.0, 0.0, 0.0]])
    F = np.concatenate([tm.faces, cm.faces + len(tm.vertices)])
    mesh = validate(V, F)
    frames = mesh.frames
    ff = FrameField.from_world(frames, np.concatenate([tf.u, cf.u]), np.concatenate([tf.v, cf.v]))
    result = quadrangulate(mesh, ff)
    topo = _check_valid(mesh, result, hausdorff_limit=0.02)
    assert topo["euler_characteristic"] == 2
    assert _irregular_counts(result) == {3: 8}


def test_errors_are_mesh_errors(torus_case):
    mesh, ff = torus_case
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, FrameField.from_world(validate(*cube(3, quads=False)).frames, np.ones((108, 3)), np.ones((108, 3))))
    assert err.value.code == "field_mismatch"
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, ff, scale=1.0, target_faces=10)
    assert err.value.code == "invalid_parameter"
    for scale in (-1.0, 1e308, 1e-300, float("nan")):  # a typo, not a size: refused before any solve
        with pytest.raises(MeshError) as err:
            quadrangulate(mesh, ff, scale=scale)
        assert err.value.code == "invalid_parameter"
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, ff, scale=1e-3)  # a real size, but millions of quads on a torus: refused before solving
    assert err.value.code == "too_many_quads"
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, ff, time_limit=1e-9)
    assert err.value.code == "timeout" and "jacobian" in err.value.detail
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, ff, scale=100.0)
    assert err.value.code == "no_quads"


def test_tiny_meshes_give_a_quad_or_a_clear_error():
    square = validate(np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]]))
    result = quadrangulate(square, curvature_field(square))
    assert len(result.quads) == 1 and sorted(result.quads[0].tolist()) == [0, 1, 2, 3]
    triangle = validate(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    with pytest.raises(MeshError) as err:  # one face: no dual tree
        quadrangulate(triangle, curvature_field(triangle))
    assert err.value.code == "no_quads"


def test_a_map_collapsed_onto_a_line_is_refused_not_traced():
    """A 16-sided needle with one band of 5:0.004 triangles, along a field that keeps its caps' index +1 poles:
    the map collapses into a thin strip millions of grid units long, which the extractor would trace for ever.
    With the poles split into quarter cones, the same needle gets a closed quad mesh."""
    import trimesh

    needle = trimesh.creation.cylinder(radius=0.01, height=5.0, sections=16)
    mesh = validate(np.asarray(needle.vertices), np.asarray(needle.faces))
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, curvature_field(mesh, split_poles=False), target_faces=500)
    assert err.value.code == "parametrization_failed" and "collapsed" in err.value.detail
    result = quadrangulate(mesh, curvature_field(mesh), target_faces=500)
    assert result.report["checks"]["closed"] and result.report["flipped_triangles"] == 0


@pytest.mark.slow
def test_cli_writes_quads(tmp_path, torus_case):
    mesh, ff = torus_case
    write_obj(tmp_path / "t.obj", mesh.vertices, mesh.faces)
    save_json(ff, tmp_path / "f.json")
    proc = subprocess.run(
        [sys.executable, "-m", "core.cli", "quad", str(tmp_path / "t.obj"), "-o", str(tmp_path / "q.obj"),
         "--field", str(tmp_path / "f.json"), "--target-faces", "500", "--report", str(tmp_path / "r.json")],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    faces = [line.split() for line in (tmp_path / "q.obj").read_text().splitlines() if line.startswith("f ")]
    assert faces and all(len(f) == 5 for f in faces)
    assert 400 <= len(faces) <= 600
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["checks"]["closed"] and set(report["timings"]) >= {"jacobian", "matching", "cut_graph", "extract"}
    bad = subprocess.run(
        [sys.executable, "-m", "core.cli", "quad", str(tmp_path / "t.obj"), "-o", str(tmp_path / "q.obj"), "--field", str(tmp_path / "missing.json")],
        capture_output=True, text=True, timeout=300,
    )
    assert bad.returncode == 2 and "error" in bad.stderr and "Traceback" not in bad.stderr
    ply = subprocess.run(
        [sys.executable, "-m", "core.cli", "quad", str(tmp_path / "t.obj"), "-o", str(tmp_path / "q.ply"), "--field", str(tmp_path / "f.json")],
        capture_output=True, text=True, timeout=300,
    )
    assert ply.returncode == 2 and ".obj" in ply.stderr and "Traceback" not in ply.stderr


@pytest.mark.slow
def test_cli_curvature_method(tmp_path):
    V, F = torus()
    write_obj(tmp_path / "t.obj", V, F)
    proc = subprocess.run(
        [sys.executable, "-m", "core.cli", "quad", str(tmp_path / "t.obj"), "-o", str(tmp_path / "q.obj"), "--method", "curvature", "--target-faces", "800"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    faces = [line.split() for line in (tmp_path / "q.obj").read_text().splitlines() if line.startswith("f ")]
    assert 640 <= len(faces) <= 960 and all(len(f) == 5 for f in faces)


def test_flip_repair_keeps_the_same_moves_whatever_the_batch():
    """Solving the next moves together must not change which moves are kept, and a kept move lowers the flips."""
    rng = np.random.default_rng(3)
    n_y, n_w = 30, 8
    A = rng.normal(size=(n_y + n_w, n_y + n_w))
    K = sp.csr_matrix(A @ A.T + (n_y + n_w) * np.eye(n_y + n_w))
    rhs = rng.normal(size=n_y + n_w) * 20
    z0, resolve, _, _ = solve_rounded(K, rhs, n_y)
    cone_slots = {10: 0, 11: 2, 12: 4, 13: 6}
    goal = z0[n_y:] + rng.integers(-2, 3, size=n_w)

    def flipped_faces(z):  # one "flipped face" per grid unit away from the goal, so moves can help
        return np.arange(int(np.abs(z[n_y:] - goal).sum()))

    def candidate_moves(z, faces):
        return [(c, m) for c in cone_slots for m in ((1, 0), (-1, 0), (0, 1), (0, -1))]

    results = [repair_flips(z0, n_y, resolve, flipped_faces, cone_slots, candidate_moves, max_trials=40, batch=b) for b in (1, 3, 4, 16)]
    for z, kept in results:
        np.testing.assert_allclose(z, results[0][0], atol=1e-9)
        assert kept == results[0][1] > 0
    assert len(flipped_faces(results[0][0])) == len(flipped_faces(z0)) - results[0][1]



def test_a_quad_mesh_covering_a_sliver_of_the_surface_is_a_failed_map(torus_case, keep_two_quads):
    mesh, ff = torus_case
    keep_two_quads()
    with pytest.raises(MeshError) as err:
        quadrangulate(mesh, ff)
    assert err.value.code == "parametrization_failed" and "covers only 0 % of the surface" in err.value.detail


def test_a_closed_surface_whose_quads_keep_many_holes_is_refused():
    """Holes left open on a closed input are a failed map (parametrization_failed, so the pipeline's retries take
    over) once they hold more than MAX_OPEN_EDGE_SHARE of the edges; an odd hole or two, or any hole of an open
    input, is not."""
    from core.quadrangulate import MAX_OPEN_EDGE_SHARE, _refuse_open

    closed, open_grid = validate(*sphere(2)), validate(*grid(quads=False))
    quads = 10_000
    allowed = int(MAX_OPEN_EDGE_SHARE * 2 * quads)
    few = [{"size": 5, "reason": "odd length"}] * (allowed // 5)
    many = few + [{"size": 5, "reason": "odd length"}]
    _refuse_open(closed, quads, few, quads)
    _refuse_open(open_grid, quads, many, quads)
    with pytest.raises(MeshError) as err:
        _refuse_open(closed, quads, many, quads)
    assert err.value.code == "parametrization_failed" and f"{len(many)} holes ({5 * len(many)} edges)" in err.value.detail
