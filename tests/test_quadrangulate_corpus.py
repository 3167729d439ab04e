"""Robustness corpus: every input gives its expected outcome, a valid quad mesh of about the expected size or a named MeshError.

Each case builds a triangle mesh and a frame field (GT from an expert quad mesh, curvature, or
the shipped network), runs quadrangulate() with a per-stage time limit, and checks: pure quads,
manifold, consistently oriented, closed iff the input is closed, one-sided Hausdorff distance
output -> input within 1% of the bounding-box diagonal, no degenerate quads, and a quad count
within QUAD_COUNT_BOUNDS of the expected one. A MeshError is accepted only where EXPECTED names
its code; any other exception fails the case.

``python tests/test_quadrangulate_corpus.py [--slow]`` prints the table of results.
"""
from __future__ import annotations

import sys
import time
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from meshes import MAKEHUMAN, body_q, body_triangles, cube, sphere, torus

from core.mesh import MeshError, TriMesh, edge_topology, validate
from core.mesh.quadmesh import irregular_vertices, topology_report
from core.quadrangulate import quadrangulate
from core.quality.report import hausdorff

#: seconds per quadrangulation stage
TIME_LIMIT = 60.0
DATA = Path(__file__).resolve().parents[1] / "data" / "mh8k"


# ---------------------------------------------------------------- inputs

def _trimesh_surface(name: str, **kw) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    s = getattr(trimesh.creation, name)(**kw)
    return np.asarray(s.vertices, float), np.asarray(s.faces, np.int64)


def _capped_cylinder():
    """A CAD-like solid: two flat caps meet the side at sharp circular creases."""
    import trimesh

    V, F = _trimesh_surface("cylinder", radius=0.5, height=1.5, sections=48)
    return trimesh.remesh.subdivide_to_size(V, F, max_edge=0.1)


def _remeshed(V, F, faces: int):
    from core.mesh.remesh import isotropic_remesh

    return isotropic_remesh(V, F, faces)


def _open_cylinder(n_around: int = 48, n_along: int = 30, radius: float = 0.5, height: float = 2.0):
    i, j = np.meshgrid(np.arange(n_around), np.arange(n_along + 1), indexing="ij")
    a = 2 * np.pi * i / n_around
    V = np.stack([radius * np.cos(a), radius * np.sin(a), height * j / n_along], -1).reshape(-1, 3)
    idx = lambda p, q: (p % n_around) * (n_along + 1) + q
    p, q = np.meshgrid(np.arange(n_around), np.arange(n_along), indexing="ij")
    quads = np.stack([idx(p, q), idx(p + 1, q), idx(p + 1, q + 1), idx(p, q + 1)], -1).reshape(-1, 4)
    return V, np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _disc(rings: int = 20):
    from scipy.spatial import Delaunay

    pts = [np.zeros(2)]
    for r in range(1, rings + 1):
        k = 6 * r
        a = 2 * np.pi * (np.arange(k) + 0.5 * (r % 2)) / k
        pts.append(np.stack([r * np.cos(a), r * np.sin(a)], 1) / rings)
    P = np.concatenate([p.reshape(-1, 2) for p in pts])
    F = Delaunay(P).simplices
    return np.concatenate([P, np.zeros((len(P), 1))], 1), F


def _keep_faces(V, F, keep):
    F = F[keep]
    used, inv = np.unique(F, return_inverse=True)
    return V[used], inv.reshape(-1, 3)


def _hemisphere():
    V, F = sphere(4)
    return _keep_faces(V, F, V[F].mean(1)[:, 2] > 0)


def _noisy_sphere(seed: int = 0):
    V, F = sphere(4)
    import trimesh

    n = np.asarray(trimesh.Trimesh(V, F, process=False).vertex_normals)
    h = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean()
    return V + 0.15 * h * np.random.default_rng(seed).standard_normal((len(V), 1)) * n, F


def _flat_ellipsoid():
    V, F = sphere(4)
    return V * np.array([1.0, 0.7, 0.12]), F


def _thin_box():
    import trimesh

    V, F = _trimesh_surface("box", extents=[4.0, 0.25, 0.25])
    V, F = trimesh.remesh.subdivide_to_size(V, F, max_edge=0.05)  # 12 huge triangles: split before remeshing
    return _remeshed(V, F, 6000)


def _body_cut(faces: int):
    V, F = body_triangles(faces)
    # cut the body below the knees: an open mesh with two boundary loops
    y = V[F].mean(1)[:, 1]
    return _keep_faces(V, F, y > V[:, 1].min() + 0.25 * np.ptp(V[:, 1]))


@cache
def _makehuman_sample(index: int, faces: int):
    from training.dataset import make_sample, plan
    from training.makehuman import load_model

    spec = plan(4 * index + 4, 0, 0, seed=7)[4 * index + index % 4]
    s = make_sample(load_model(str(MAKEHUMAN)), spec, faces)
    return s["tri_vertices"].astype(float), s["tri_faces"].astype(np.int64), s["quad_vertices"].astype(float), s["quad_faces"].astype(np.int64)


def _dataset_sample(k: int):
    files = sorted((DATA / "test").glob("*.npz"))
    z = np.load(files[k % len(files)])
    return z["tri_vertices"].astype(float), z["tri_faces"].astype(np.int64), z["quad_vertices"].astype(float), z["quad_faces"].astype(np.int64)


# ---------------------------------------------------------------- fields

def _field(kind: str, mesh: TriMesh, quad_mesh=None):
    if kind == "gt":
        from core.fields.gt import gt_field

        return gt_field(mesh.vertices, mesh.faces, *quad_mesh)
    if kind == "curvature":
        from core.fields.curvature import curvature_field

        return curvature_field(mesh)
    from core.learned.infer import learned_field

    return learned_field(mesh)


# name -> (builder returning (V, F, expert quad mesh or None), field kind, needs MakeHuman, slow)
def _body(faces):
    return lambda: (*body_triangles(faces), body_q())


def _mh(index, faces=6000):
    return lambda: (lambda s: (s[0], s[1], (s[2], s[3])))(_makehuman_sample(index, faces))


def _ds(k):
    return lambda: (lambda s: (s[0], s[1], (s[2], s[3])))(_dataset_sample(k))


def _plain(build):
    return lambda: (*build(), None)


CASES = {
    "torus/curvature": (_plain(lambda: torus(64, 32)), "curvature", False, False),
    "sphere/curvature": (_plain(lambda: sphere(4)), "curvature", False, False),
    "cube-remeshed/curvature": (_plain(lambda: _remeshed(*cube(8, quads=False), 4000)), "curvature", False, False),
    "capped-cylinder/curvature": (_plain(_capped_cylinder), "curvature", False, False),
    "capsule/curvature": (_plain(lambda: _trimesh_surface("capsule", height=2.0, radius=0.5, count=[48, 48])), "curvature", False, False),
    "open-cylinder/curvature": (_plain(_open_cylinder), "curvature", False, False),
    "disc/curvature": (_plain(_disc), "curvature", False, False),
    "hemisphere/curvature": (_plain(_hemisphere), "curvature", False, False),
    "noisy-sphere/curvature": (_plain(_noisy_sphere), "curvature", False, False),
    "flat-ellipsoid/curvature": (_plain(_flat_ellipsoid), "curvature", False, False),
    "thin-box/curvature": (_plain(_thin_box), "curvature", False, False),
    "body5k/gt": (_body(5000), "gt", True, True),
    "body10k/gt": (_body(10000), "gt", True, True),
    "body20k/gt": (_body(20000), "gt", True, True),
    "body80k/gt": (_body(80000), "gt", True, True),
    "body10k/curvature": (_body(10000), "curvature", True, True),
    "body10k/learned": (_body(10000), "learned", True, True),
    "body40k/learned": (_body(40000), "learned", True, True),  # finer than the network's mesh: transferred
    "body10k-cut/curvature": (_plain(lambda: _body_cut(10000)), "curvature", True, True),
    "makehuman-a/gt": (_mh(0), "gt", True, True),
    "makehuman-b/gt": (_mh(1), "gt", True, True),
    "makehuman-b/learned": (_mh(1), "learned", True, True),
    "makehuman-c/curvature": (_mh(2), "curvature", True, True),
    "mh8k-test-0/gt": (_ds(0), "gt", "data", True),
    "mh8k-test-5/learned": (_ds(5), "learned", "data", True),
    "body200k/gt": (_body(200000), "gt", True, True),
}

#: each case's expected outcome: about this many quads (within QUAD_COUNT_BOUNDS of it), or the named error code
EXPECTED: dict[str, int | str] = {
    "torus/curvature": 1490,
    "sphere/curvature": 2206,
    "cube-remeshed/curvature": 3077,
    "capped-cylinder/curvature": 2614,
    "capsule/curvature": 1784,
    "open-cylinder/curvature": 1134,
    "disc/curvature": 1026,
    "hemisphere/curvature": 1071,
    "noisy-sphere/curvature": 2280,
    "flat-ellipsoid/curvature": 1726,
    "thin-box/curvature": 2471,
    "body5k/gt": 39411,
    "body10k/gt": 44143,
    "body20k/gt": 52024,
    "body80k/gt": 52436,
    "body10k/curvature": 4242,
    "body10k/learned": 42992,
    "body40k/learned": 51749,
    "body10k-cut/curvature": 3424,
    "makehuman-a/gt": 42470,
    "makehuman-b/gt": 39010,
    "makehuman-b/learned": 45864,
    "makehuman-c/curvature": 2610,
    "mh8k-test-0/gt": 41932,
    "mh8k-test-5/learned": 37786,
    "body200k/gt": 53130,
}
#: the quad count may move within these factors of the expected one (the greedy rounding breaks ties by the last bits)
QUAD_COUNT_BOUNDS = (0.8, 1.25)

#: cases measured to miss a requirement today, with the cause; strict, so a fix shows up as XPASS.
KNOWN_FAILURES: dict[str, str] = {}


def run_case(name: str) -> dict:
    """Quadrangulate one corpus input and check the result; a row of the table."""
    build, kind, _, _ = CASES[name]
    V, F, quad_mesh = build()
    mesh = validate(V, F)
    field = _field(kind, mesh, quad_mesh)
    closed_in = not (edge_topology(mesh.faces).edge_faces < 0).any()
    t0 = time.perf_counter()
    try:
        result = quadrangulate(mesh, field, time_limit=TIME_LIMIT)
    except MeshError as err:
        return {"name": name, "input_faces": len(mesh.faces), "error": err.code, "detail": err.detail, "seconds": time.perf_counter() - t0}
    seconds = time.perf_counter() - t0
    Q, QV = result.quads, result.vertices
    topo = topology_report(Q, len(QV))
    p = QV[Q]
    area = 0.5 * (np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
                  + np.linalg.norm(np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]), axis=1))
    srt = np.sort(Q, axis=1)
    diag = mesh.bbox_diagonal()
    holes = result.report["checks"].get("holes", {})
    return {
        "name": name,
        "input_faces": len(mesh.faces),
        "quads": len(Q),
        "irregular": int(sum(len(v) for v in irregular_vertices(Q, len(QV)).values())),
        "closed_in": closed_in,
        "closed_out": topo["closed"],
        "manifold": topo["manifold_edges"],
        "oriented": topo["consistently_oriented"],
        "hausdorff": hausdorff(mesh.vertices, mesh.faces, QV, Q, samples=20000)["quad_to_input"],
        "degenerate": int((srt[:, 1:] == srt[:, :-1]).any(axis=1).sum() + (area <= 1e-10 * diag**2).sum()),
        "flipped": result.report["flipped_triangles"],
        "holes_filled": holes.get("holes_filled", 0),
        "hole_sizes": holes.get("hole_sizes", []),
        "holes_left": holes.get("holes_left", []),
        "seconds": seconds,
    }


def check_row(row: dict) -> None:
    """The row's outcome is its expected one: the named error with a sentence, or a valid mesh of about the expected size."""
    expected = EXPECTED[row["name"]]
    if isinstance(expected, str) or "error" in row:
        assert row.get("error") == expected and row["detail"], row
        return
    low, high = QUAD_COUNT_BOUNDS
    assert low * expected <= row["quads"] <= high * expected, row
    assert row["manifold"] and row["oriented"], row
    assert row["closed_out"] == row["closed_in"], row
    assert row["hausdorff"] <= 0.01, row
    assert row["degenerate"] == 0, row


def _params():
    out = []
    for name, (_, _, needs, slow) in CASES.items():
        marks = [pytest.mark.slow] if slow else []
        if name in KNOWN_FAILURES:
            marks.append(pytest.mark.xfail(strict=True, raises=AssertionError, reason=KNOWN_FAILURES[name]))
        if needs is True:
            marks.append(pytest.mark.skipif(not MAKEHUMAN.exists(), reason="MakeHuman assets not available"))
        if needs == "data":
            marks.append(pytest.mark.skipif(not DATA.exists(), reason="no data/mh8k dataset"))
        out.append(pytest.param(name, marks=marks, id=name))
    return out


@pytest.mark.parametrize("name", _params())
def test_corpus_input_gives_a_valid_quad_mesh_or_a_clear_error(name):
    check_row(run_case(name))


@pytest.mark.slow
def test_a_blown_up_parametrization_is_refused_with_its_cause(monkeypatch):
    # the principal-direction field of a capsule turns once around each pole (index +1, a
    # valence-0 cone): the seamless map folds and the error says why instead of extracting millions of quads.
    # The curvature field splits such poles (its re-solves, then core.fields.pole_split); without both it keeps them.
    import core.fields.curvature

    monkeypatch.setattr(core.fields.curvature, "MAX_SPLIT_ROUNDS", 0)
    monkeypatch.setattr(core.fields.curvature, "spread_poles", lambda mesh, field, *args: field)
    row = run_case("capsule/curvature")
    assert row.get("error") == "parametrization_failed", row
    assert "2 singularities of index ±1" in row["detail"]


def _table(names: list[str]) -> None:
    print("| input | input faces | quads | irregular | closed in/out | holes filled (sizes) | flipped | Hausdorff | s | result |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        try:
            row = run_case(name)
            check_row(row)
            verdict = "ok" if "error" not in row else f"MeshError {row['error']}: {row['detail']}"
        except AssertionError:
            verdict = "FAILED" + (" (known: " + KNOWN_FAILURES[name] + ")" if name in KNOWN_FAILURES else "")
        except Exception as err:  # the table shows what went wrong instead of stopping
            row, verdict = {"name": name}, f"CRASH {type(err).__name__}: {err}"
        if "quads" in row:
            print(f"| {name} | {row['input_faces']} | {row['quads']} | {row['irregular']} | {row['closed_in']}/{row['closed_out']} | "
                  f"{row['holes_filled']} {row['hole_sizes'] or ''}{' left ' + str(row['holes_left']) if row['holes_left'] else ''} | "
                  f"{row['flipped']} | {row['hausdorff']:.2e} | {row['seconds']:.1f} | {verdict} |", flush=True)
        else:
            print(f"| {name} | {row.get('input_faces', '')} | | | | | | | {row.get('seconds', 0):.1f} | {verdict} |", flush=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    slow = "--slow" in args
    chosen = [a for a in args if not a.startswith("--")]
    names = chosen or [n for n, (_, _, needs, s) in CASES.items()
                       if (slow or not s) and (needs is not True or MAKEHUMAN.exists()) and (needs != "data" or DATA.exists())]
    _table(names)
