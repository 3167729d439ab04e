"""Quad extraction from integer-grid maps built analytically (no parametrization solver needed)."""
from __future__ import annotations

import numpy as np
import pytest
from meshes import cube, torus
from scipy.spatial import Delaunay

from core.mesh import MeshError
from core.mesh.quadmesh import irregular_vertices, topology_report
from core.quadrangulate.extract import ExtractResult, _rot, extract_quads, warm_up


# ---------------------------------------------------------------- analytic integer-grid maps
def rectangle(W: float, H: float, n_inner: int, seed: int, boundary_step: float = 0.25):
    """Irregular Delaunay triangulation of [0,W]x[0,H] (z = 0), counter-clockwise."""
    rng = np.random.default_rng(seed)
    nx, ny = int(round(W / boundary_step)), int(round(H / boundary_step))
    bx = np.concatenate([np.linspace(0, W, nx + 1)[:-1], np.full(ny, W), np.linspace(W, 0, nx + 1)[:-1], np.zeros(ny)])
    by = np.concatenate([np.zeros(nx), np.linspace(0, H, ny + 1)[:-1], np.full(nx, H), np.linspace(H, 0, ny + 1)[:-1]])
    pts = np.concatenate([np.stack([bx, by], 1), rng.uniform([0.03, 0.03], [W - 0.03, H - 0.03], (n_inner, 2))])
    tri = Delaunay(pts).simplices.astype(np.int64)
    _orient_ccw(pts, tri)
    return np.c_[pts, np.zeros(len(pts))], tri


def _orient_ccw(pts2d: np.ndarray, tri: np.ndarray) -> None:
    a = pts2d[tri]
    cr = (a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0])
    tri[cr < 0] = tri[cr < 0][:, ::-1]


def torus_uv(n_major: int, n_minor: int, periods: tuple[int, int]):
    """tests.meshes torus with uv = (A·φ/2π, B·θ/2π) per corner, cut along the seams."""
    V, F = torus(n_major, n_minor)
    ij = np.stack([np.arange(len(V)) // n_minor, np.arange(len(V)) % n_minor], 1)
    c = ij[F].astype(float)
    for ax, n in ((0, n_major), (1, n_minor)):
        low = c[:, :, ax].min(1, keepdims=True)
        c[:, :, ax] = np.where(c[:, :, ax] - low > n / 2, c[:, :, ax] - n, c[:, :, ax])
    return V, F, c * np.array([periods[0] / n_major, periods[1] / n_minor])


def cube_uv(n: int, N: int):
    """tests.meshes cube (n×n quads a side, triangulated); each side its own [0,N]² chart."""
    V, F = cube(n, quads=False)
    P = V[F]
    nrm = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    axis = np.abs(nrm).argmax(1)
    uv = np.zeros((len(F), 3, 2))
    for f in range(len(F)):
        a1, a2 = [k for k in range(3) if k != axis[f]]
        s, t = (P[f, :, a1] + 0.5) * N, (P[f, :, a2] + 0.5) * N
        if (s[1] - s[0]) * (t[2] - t[0]) - (t[1] - t[0]) * (s[2] - s[0]) < 0:
            s, t = t, s
        uv[f, :, 0], uv[f, :, 1] = s, t
    return V, F, uv


def star_uv(sectors: int, n: int, N: int):
    """A disc of ``sectors`` squares [0,N]² around one vertex: a cone point of valence ``sectors``.

    Sector k lies in the plane spanned by e_k, e_{k+1} (e_k at angle 2πk/sectors); its edge
    t = 0 is glued to sector k-1's edge s = 0, a quarter-turn transition.
    """
    g = np.linspace(0, 1, n + 1)
    s, t = np.meshgrid(g, g, indexing="ij")
    idx = lambda a, b: a * (n + 1) + b
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    quads = np.stack([idx(a, b), idx(a + 1, b), idx(a + 1, b + 1), idx(a, b + 1)], -1).reshape(-1, 4)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    ang = 2 * np.pi * np.arange(sectors + 1) / sectors
    e = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], 1)
    pts, faces, uv = [], [], []
    for k in range(sectors):
        P = s.reshape(-1, 1) * e[k] + t.reshape(-1, 1) * e[k + 1]
        faces.append(tris + len(pts) * (n + 1) ** 2)
        pts.append(P)
        uv.append(np.stack([s.ravel(), t.ravel()], 1)[tris] * N)
    V = np.concatenate(pts)
    F = np.concatenate(faces)
    key = np.round(V * 1e6).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return V[first], inverse.reshape(-1)[F], np.concatenate(uv)


def l_shape(seed: int):
    """[0,4]² without [2,4]x[2,4], irregularly triangulated, with uv = xy (a concave corner)."""
    rng = np.random.default_rng(seed)
    corners = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4], [0, 0]], float)
    boundary = np.concatenate([np.linspace(a, b, int(np.abs(b - a).sum() * 4) + 1)[:-1] for a, b in zip(corners[:-1], corners[1:])])
    inner = rng.uniform(0.05, 3.95, (400, 2))
    inner = inner[((inner < 1.95).any(1)) & (inner < 3.95).all(1)][:120]
    pts = np.concatenate([boundary, inner])
    tri = Delaunay(pts).simplices.astype(np.int64)
    keep = ~((pts[tri].mean(1) > 2.0).all(1))
    tri = tri[keep]
    _orient_ccw(pts, tri)
    used, tri = np.unique(tri, return_inverse=True)
    V = np.c_[pts[used], np.zeros(len(used))]
    return V, tri.reshape(-1, 3), V[tri.reshape(-1, 3)][:, :, :2].copy()


def cylinder_uv(n_around: int, n_up: int, periods: int, height_units: int):
    """Open tube of radius 1, height 2, cut along one generator: the seam is a translation."""
    i, j = np.meshgrid(np.arange(n_around), np.arange(n_up + 1), indexing="ij")
    phi = 2 * np.pi * i / n_around
    V = np.stack([np.cos(phi), np.sin(phi), 2.0 * j / n_up], -1).reshape(-1, 3)
    idx = lambda a, b: (a % n_around) * (n_up + 1) + b
    a, b = np.meshgrid(np.arange(n_around), np.arange(n_up), indexing="ij")
    Q = np.stack([idx(a, b), idx(a + 1, b), idx(a + 1, b + 1), idx(a, b + 1)], -1).reshape(-1, 4)
    A = np.stack([a, a + 1, a + 1, a], -1).reshape(-1, 4).astype(float)  # unwrapped column per corner
    B = np.stack([b, b, b + 1, b + 1], -1).reshape(-1, 4).astype(float)
    F = np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]])
    s = np.concatenate([A[:, [0, 1, 2]], A[:, [0, 2, 3]]]) * periods / n_around
    t = np.concatenate([B[:, [0, 1, 2]], B[:, [0, 2, 3]]]) * height_units / n_up
    return V, F, np.stack([s, t], -1)


def scramble(uv: np.ndarray, seed: int) -> np.ndarray:
    """Give every triangle its own chart: a random quarter turn plus integer translation."""
    rng = np.random.default_rng(seed)
    r, t = rng.integers(0, 4, len(uv)), rng.integers(-40, 40, (len(uv), 2))
    return np.stack([_rot(r, uv[:, c]) + t for c in range(3)], 1)


def vertex_manifold(quads: np.ndarray, n: int) -> bool:
    """Every vertex's quads form one fan (linked through edges at that vertex)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    if len(quads) == 0:
        return True
    corner = np.arange(quads.size).reshape(-1, 4)
    v = quads.ravel()
    keys, ids = [], []
    for w in (np.roll(quads, -1, 1).ravel(), np.roll(quads, 1, 1).ravel()):  # the two edges at each corner
        keys.append(v * n + w)
        ids.append(corner.ravel())
    keys, ids = np.concatenate(keys), np.concatenate(ids)
    order = np.argsort(keys, kind="stable")
    keys, ids = keys[order], ids[order]
    same = keys[1:] == keys[:-1]  # two corners at v on the same edge (v, w)
    g = sp.coo_matrix((np.ones(same.sum()), (ids[:-1][same], ids[1:][same])), shape=(quads.size, quads.size))
    _, label = connected_components(g, directed=False)
    return len(np.unique(np.stack([v, label], 1), axis=0)) == len(np.unique(v))


def check_valid(res: ExtractResult, closed: bool) -> dict:
    n = len(res.vertices)
    topo = topology_report(res.quads, n)
    assert vertex_manifold(res.quads, n)
    assert res.quads.shape[1] == 4 and res.quads.dtype == np.int64
    assert topo["manifold_edges"] and topo["consistently_oriented"]
    assert topo["closed"] == closed
    assert len(np.unique(res.quads)) == n  # no unused vertices
    assert all(len(set(q)) == 4 for q in res.quads.tolist())
    return topo


def on_surface(res: ExtractResult, V: np.ndarray, F: np.ndarray) -> bool:
    import igl

    d2, _, _ = igl.point_mesh_squared_distance(res.vertices, V, F)
    return bool(np.sqrt(d2).max() < 1e-9)


def normals_agree(res: ExtractResult, V: np.ndarray, F: np.ndarray) -> bool:
    """Every quad's normal points like the nearest input triangle's normal."""
    import igl

    X, Q = res.vertices, res.quads
    qn = np.cross(X[Q[:, 2]] - X[Q[:, 0]], X[Q[:, 3]] - X[Q[:, 1]])
    tn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    _, near, _ = igl.point_mesh_squared_distance(X[Q].mean(1), V, F)
    return bool(((qn * tn[near]).sum(1) > 0).all())


# ---------------------------------------------------------------- tests
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rectangle_affine_map_gives_exact_grid(seed):
    W, H = 4.0, 6.0
    V, F = rectangle(W, H, 250, seed)
    scale, shift = np.array([2.5, 1.5]), np.array([3.0, -2.0])  # s in [3,13], t in [-2,7]
    res = extract_quads(V, F, V[F][:, :, :2] * scale + shift)
    topo = check_valid(res, closed=False)
    assert len(res.quads) == 10 * 9 and len(res.vertices) == 11 * 10
    assert topo["euler_characteristic"] == 1 and topo["boundary_edges"] == 2 * (10 + 9)
    uv = res.vertices[:, :2] * scale + shift
    assert np.abs(uv - np.round(uv)).max() < 1e-9 and np.abs(res.vertices[:, 2]).max() == 0
    assert len(np.unique(np.round(uv), axis=0)) == len(uv)  # each integer point once
    assert normals_agree(res, V, F)
    assert irregular_vertices(res.quads, len(res.vertices)) == {}
    rep = res.report
    assert rep["grid_vertices_in_faces"] + rep["grid_vertices_on_edges"] + rep["grid_vertices_on_vertices"] == 110
    assert rep["open_half_edges"] == rep["non_quad_cycles_dropped"] == rep["flipped_triangles"] == 0


@pytest.mark.parametrize("periods", [(12, 6), (17, 9), (48, 24), (96, 48)])
def test_torus_with_cut_is_closed_and_regular(periods):
    V, F, uv = torus_uv(48, 24, periods)
    res = extract_quads(V, F, uv)
    topo = check_valid(res, closed=True)
    assert len(res.quads) == periods[0] * periods[1]
    assert topo["euler_characteristic"] == 0
    assert irregular_vertices(res.quads, len(res.vertices)) == {}
    assert res.report["cut_edges"] > 0 and res.report["transitions_over_tolerance"] == 0
    assert normals_agree(res, V, F)
    assert on_surface(res, V, F)


@pytest.mark.parametrize("seed", [0, 1])
def test_concave_boundary_corner(seed):
    V, F, uv = l_shape(seed)
    for u in (uv, scramble(uv, seed)):
        res = extract_quads(V, F, u)
        topo = check_valid(res, closed=False)
        assert len(res.quads) == 12 and len(res.vertices) == 21 and topo["euler_characteristic"] == 1
        concave = np.argmin(np.linalg.norm(res.vertices - [2, 2, 0], axis=1))
        assert np.bincount(res.quads.ravel())[concave] == 3  # three quads meet at the 270° corner
        irr = irregular_vertices(res.quads, len(res.vertices))  # a boundary vertex of valence 4
        assert list(irr) == [4] and irr[4].tolist() == [concave]


@pytest.mark.parametrize("periods,height", [(8, 3), (13, 5)])
def test_cylinder_with_cut_and_two_boundaries(periods, height):
    V, F, uv = cylinder_uv(40, 10, periods, height)
    res = extract_quads(V, F, uv)
    topo = check_valid(res, closed=False)
    assert len(res.quads) == periods * height and topo["euler_characteristic"] == 0
    assert topo["boundary_edges"] == 2 * periods
    assert irregular_vertices(res.quads, len(res.vertices)) == {}
    assert on_surface(res, V, F) and normals_agree(res, V, F)


def test_grid_points_on_mesh_vertices_and_edges_are_found_once():
    # periods equal to the resolution: every mesh vertex is an integer point
    V, F, uv = torus_uv(48, 24, (48, 24))
    rep = extract_quads(V, F, uv).report
    assert rep["grid_vertices_on_vertices"] == len(V)
    assert rep["grid_vertices_on_edges"] == rep["grid_vertices_in_faces"] == 0
    # twice the resolution: extra grid points on edge midpoints (and on the diagonals)
    res = extract_quads(V, F, uv * 2)
    rep = res.report
    assert rep["grid_vertices_on_vertices"] == len(V)
    assert rep["grid_vertices_on_edges"] == 3 * len(V) and rep["grid_vertices_in_faces"] == 0
    assert len(res.vertices) == 4 * len(V) and len(res.quads) == 4 * 48 * 24
    from scipy.spatial import cKDTree

    assert not cKDTree(res.vertices).query_pairs(1e-3)  # no duplicated points


@pytest.mark.parametrize("n,N", [(4, 4), (4, 3), (4, 8), (6, 5), (3, 7)])
def test_cube_charts_with_rotation_transitions(n, N):
    V, F, uv = cube_uv(n, N)
    res = extract_quads(V, F, uv)
    topo = check_valid(res, closed=True)
    assert len(res.quads) == 6 * N * N and topo["euler_characteristic"] == 2
    irr = irregular_vertices(res.quads, len(res.vertices))
    assert set(irr) == {3} and len(irr[3]) == 8
    assert np.allclose(np.abs(res.vertices[irr[3]]), 0.5)  # at the cube's corners
    assert on_surface(res, V, F)
    assert res.report["rotated_edges"] > 0 and res.report["transitions_over_tolerance"] == 0
    assert res.report["cones_valence_3"] == 8 and res.report["cones_valence_5"] == 0
    assert normals_agree(res, V, F)


@pytest.mark.parametrize("sectors", [3, 4, 5, 6])
def test_cone_point_valence(sectors):
    V, F, uv = star_uv(sectors, 5, 3)
    res = extract_quads(V, F, uv)
    check_valid(res, closed=False)
    assert len(res.quads) == sectors * 9
    irr = irregular_vertices(res.quads, len(res.vertices))
    if sectors == 4:
        assert irr == {}
    else:
        assert set(irr) == {sectors} and np.allclose(res.vertices[irr[sectors][0]], 0)
    cones = {3: "cones_valence_3", 5: "cones_valence_5", 6: "cones_half_turn"}
    for valence, name in cones.items():
        assert res.report[name] == (1 if valence == sectors else 0)
    assert normals_agree(res, V, F)


@pytest.mark.parametrize("make", [lambda: torus_uv(48, 24, (17, 9)), lambda: cube_uv(4, 3), lambda: star_uv(5, 5, 3)])
def test_result_does_not_depend_on_the_per_face_charts(make):
    V, F, uv = make()
    ref = extract_quads(V, F, uv)
    res = extract_quads(V, F, scramble(uv, 7))
    assert len(res.quads) == len(ref.quads) and res.report["cut_edges"] > ref.report["cut_edges"]
    a = np.unique(np.round(ref.vertices, 9), axis=0)
    b = np.unique(np.round(res.vertices, 9), axis=0)
    assert np.allclose(a, b, atol=1e-8)
    assert topology_report(res.quads, len(res.vertices)) == topology_report(ref.quads, len(ref.vertices))


def _folded_rectangle(seed: int, moves):
    V, F = rectangle(8.0, 6.0, 300, seed)
    uv2 = V[:, :2].copy()
    for v, target in moves(uv2):
        uv2[v] = target
    a, b = uv2[F[:, 1]] - uv2[F[:, 0]], uv2[F[:, 2]] - uv2[F[:, 0]]
    return V, F, uv2[F], int((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] < 0).sum())


def _random_pushes(seed):
    def moves(uv2):
        rng = np.random.default_rng(seed + 10)
        inner = np.nonzero((uv2 > 0.5).all(1) & (uv2 < [7.5, 5.5]).all(1))[0]
        return [(v, uv2[v] + rng.normal(0, 0.6, 2)) for v in rng.choice(inner, 3, replace=False)]
    return moves


def _push_over_integer_point(seed):
    def moves(uv2):  # the vertex nearest (3.45, 3.4) folds its 1-ring over the integer point (3, 3)
        return [(np.argmin(np.linalg.norm(uv2 - [3.45, 3.4], axis=1)), [2.8 + 0.1 * seed, 2.75])]
    return moves


@pytest.mark.timeout(120)  # a hang guard: the extraction's speed is measured by bench/quadrangulate.py
@pytest.mark.parametrize("seed", range(4))
def test_fold_overs_without_integer_points_cost_nothing(seed):
    V, F, uv, flipped = _folded_rectangle(seed, _random_pushes(seed))
    res = extract_quads(V, F, uv)
    assert res.report["flipped_triangles"] == flipped > 0
    topo = check_valid(res, closed=False)
    assert len(res.quads) == 48 and topo["euler_characteristic"] == 1
    assert irregular_vertices(res.quads, len(res.vertices)) == {}


@pytest.mark.parametrize("seed", range(3))
def test_fold_over_showing_an_integer_point_twice_is_merged(seed):
    V, F, uv, flipped = _folded_rectangle(seed, _push_over_integer_point(seed))
    res = extract_quads(V, F, uv)
    assert res.report["flipped_triangles"] == flipped > 0
    assert res.report["fold_copies_merged"] == 1 and res.report["grid_vertices_in_faces"] == 36
    topo = check_valid(res, closed=False)
    assert len(res.quads) == 48 and topo["euler_characteristic"] == 1
    assert irregular_vertices(res.quads, len(res.vertices)) == {}


@pytest.mark.parametrize("sigma", [0.05, 0.2, 1.0])
def test_heavy_folding_still_gives_a_manifold_oriented_mesh(sigma):
    V, F = rectangle(8.0, 6.0, 300, 5)
    inner = (V[:, :2] > 0.01).all(1) & (V[:, :2] < [7.99, 5.99]).all(1)
    uv2 = V[:, :2] + np.random.default_rng(6).normal(0, sigma, (len(V), 2)) * inner[:, None]
    res = extract_quads(V, F, uv2[F])
    rep = res.report
    assert rep["flipped_triangles"] > 0 and 0 < len(res.quads) <= 48 + rep["fold_copies_merged"]
    check_valid(res, closed=False)
    torn = V[F][:, :, :2] + np.random.default_rng(5).normal(0, 0.3, (len(F), 1, 2))  # not a cut-mesh map
    rep = extract_quads(V, F, torn).report
    assert rep["transitions_over_tolerance"] > 0 and rep["open_half_edges"] > 0


@pytest.mark.parametrize("seed", range(3))
def test_mesh_edge_collapsed_onto_an_integer_point_gives_one_vertex(seed):
    V, F = rectangle(8.0, 6.0, 300, seed)
    from core.mesh import edge_topology

    E = edge_topology(F).edges
    e = E[np.argmin(np.linalg.norm(V[E].mean(1)[:, :2] - [3.0 + 0.02 * seed, 3.0], axis=1))]
    uv2 = V[:, :2].copy()
    uv2[e] = [3.0, 3.0]  # both ends of one edge on the grid point (3, 3)
    res = extract_quads(V, F, uv2[F])
    rep = res.report
    assert rep["collapsed_edges"] == 1 and rep["degenerate_triangles"] == 2 and rep["fold_copies_merged"] == 1
    topo = check_valid(res, closed=False)
    assert len(res.quads) == 48 and topo["euler_characteristic"] == 1
    assert irregular_vertices(res.quads, len(res.vertices)) == {}


def test_degenerate_and_collapsed_uv_do_not_crash():
    V, F = rectangle(3.0, 3.0, 60, 3)
    uv = V[F][:, :, :2].copy()
    uv[:5] = uv[:5, :1]  # five triangles collapsed onto a corner
    res = extract_quads(V, F, uv)
    assert res.report["degenerate_triangles"] >= 5
    check_valid(res, closed=False)
    everything_flat = extract_quads(V, F, np.zeros_like(uv))
    assert len(everything_flat.quads) == 0 and everything_flat.report["degenerate_triangles"] == len(F)


def test_transition_residual_is_reported():
    V, F, uv = torus_uv(24, 12, (6, 3))
    uv = uv + np.random.default_rng(0).normal(0, 1e-4, uv.shape)
    rep = extract_quads(V, F, uv).report
    assert rep["transitions_over_tolerance"] > 0 and rep["transition_max_residual"] > 1e-6


def test_bad_input_raises_mesh_error():
    V, F, uv = torus_uv(8, 6, (2, 2))
    with pytest.raises(MeshError):
        extract_quads(V, F, uv[:-1])
    bad = uv.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(MeshError):
        extract_quads(V, F, bad)
    with pytest.raises(MeshError, match="integer points"):
        extract_quads(V, F, uv * 1e5)
    flipped = F.copy()
    flipped[0] = flipped[0, ::-1]
    with pytest.raises(MeshError, match="oriented"):
        extract_quads(V, flipped, uv)
    third = np.array([[F[0, 1], F[0, 0], len(V) - 1]])  # a third triangle on the edge F[0, 0]-F[0, 1]
    with pytest.raises(MeshError, match="manifold"):
        extract_quads(V, np.concatenate([F, third]), np.concatenate([uv, uv[:1]]))


@pytest.mark.timeout(120)  # a hang guard: the extraction's speed is measured by bench/quadrangulate.py
def test_a_40k_triangle_torus_with_a_scrambled_map():
    V, F, uv = torus_uv(200, 100, (120, 60))
    warm_up()
    res = extract_quads(V, F, scramble(uv, 3))
    assert len(F) == 40000 and len(res.quads) == 7200


def test_filter_drops_pinches_and_double_covers():
    from core.quadrangulate.extract_filter import manifold_quads

    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 1, 0], [2, 2, 0], [1, 2, 0],
                  [-1, 0, 0], [-1, 1, 0]], float)
    up = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    bowtie = np.array([[0, 1, 2, 3], [2, 4, 5, 6]])  # two quads sharing vertex 2 only
    keep, counts = manifold_quads(bowtie, P, up)
    assert keep.sum() == 1 and not vertex_manifold(bowtie, len(P)) and vertex_manifold(bowtie[keep], len(P))
    double = np.array([[0, 1, 2, 3], [0, 3, 2, 1], [7, 0, 3, 8]])  # a quad and its back
    keep, counts = manifold_quads(double, P, up)
    assert keep.tolist() == [True, False, True] and counts["quads_against_surface"] == 1
    grid = np.array([[0, 1, 2, 3], [7, 0, 3, 8]])
    assert manifold_quads(grid, P, up)[0].all()
    twisted = np.array([[0, 3, 2, 1], [7, 8, 3, 0]])  # faces the wrong way but conflicts with nothing
    assert manifold_quads(twisted, P, up)[0].all()


@pytest.mark.parametrize("seed", range(6))
def test_rotated_grid_on_a_rectangle_gives_the_cells_inside(seed):
    """uv = a rotated, scaled, shifted copy of xy: the boundary is not an iso-line, so exactly
    the unit cells lying wholly inside the image become quads (others end open at the border)."""
    rng = np.random.default_rng(seed)
    V, F = rectangle(3.0, 2.0, 150, seed, boundary_step=0.2)
    theta, scale, shift = rng.uniform(0, np.pi / 2), rng.uniform(2.0, 4.0), rng.uniform(-5, 5, 2)
    R = scale * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    uv = V[:, :2] @ R.T + shift
    res = extract_quads(V, F, scramble(uv[F], seed))
    corners = np.array([[0, 0], [3, 0], [3, 2], [0, 2]]) @ R.T + shift
    i, j = np.meshgrid(np.arange(np.floor(corners[:, 0].min()), np.ceil(corners[:, 0].max()) + 1),
                       np.arange(np.floor(corners[:, 1].min()), np.ceil(corners[:, 1].max()) + 1), indexing="ij")
    xy = (np.stack([i.ravel(), j.ravel()], 1) - shift) @ np.linalg.inv(R).T  # integer points back in xy
    inside = ((xy > 1e-9) & (xy < [3 - 1e-9, 2 - 1e-9])).all(1).reshape(i.shape)
    cells = inside[:-1, :-1] & inside[1:, :-1] & inside[1:, 1:] & inside[:-1, 1:]
    assert len(res.quads) == cells.sum() > 0
    check_valid(res, closed=False)
    assert normals_agree(res, V, F) and res.report["open_half_edges"] > 0


@pytest.mark.parametrize("seed,sigma", [(3, 0.15), (9, 0.2)])
def test_torus_with_many_fold_overs_stays_closed(seed, sigma):
    V, F, uv = torus_uv(60, 30, (17, 9))
    noise = np.random.default_rng(seed).normal(0, sigma, (len(V), 2))  # per vertex: still seamless
    res = extract_quads(V, F, scramble(uv + noise[F], seed))
    assert res.report["flipped_triangles"] > 500 and res.report["fold_copies_merged"] > 0
    topo = check_valid(res, closed=True)
    assert len(res.quads) == 17 * 9 and topo["euler_characteristic"] == 0
    assert irregular_vertices(res.quads, len(res.vertices)) == {}
