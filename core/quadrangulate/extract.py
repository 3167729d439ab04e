"""Quad extraction from an integer-grid map (the QEx idea, Ebke, Bommes, Campen, Kobbelt 2013).

Input: a triangle mesh and a per-corner parametrization ``uv[f, c] = (s, t)`` on a cut mesh.
Across an interior edge the two faces' charts differ by a transition ``x -> R^r x + (a, b)``
(quarter turns r, integer translation), recovered here from the corner values. Every integer
point of (s, t) on the surface becomes a quad vertex, every integer iso-line segment between
two of them a quad edge, and the faces are found by walking the edges around each vertex.

How consistency is kept: each surface point has one owner decided once — a mesh vertex (its
uv is integer in one coordinate or both), an edge (the point is computed in the edge's
canonical chart, the first face of the edge; the other face maps its iso-lines into that
chart with exact integer arithmetic), or a face interior (farther than ``EPS`` from every
edge). Corner values within ``SNAP_TOL`` of an integer are snapped, and the corners around
each vertex are rewritten from one corner through the exact transitions, so integer values
(singularities, the cut) are exact in every chart. Flipped and degenerate triangles carry no
vertices; iso-lines run through them, so a fold-over that holds no integer point costs
nothing, and what cannot be closed into quads is reported.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from core.mesh import MeshError, edge_topology
from core.quadrangulate import extract_kernels as K
from core.quadrangulate.extract_filter import manifold_quads, surface_normals

#: corner coordinates this close to an integer are taken as that integer
SNAP_TOL = 1e-9
#: integer points closer than this (uv units) to an edge belong to the edge
EPS = 1e-10
#: triangles with |signed uv area| at most this are degenerate
AREA_TOL = 1e-12
#: transition residuals above this are reported
RESIDUAL_TOL = 1e-6
#: most integer points the triangles' uv bounding boxes may hold (time and memory bound)
MAX_BOX_POINTS = 100_000_000

_COS = np.array([1, 0, -1, 0])
_SIN = np.array([0, 1, 0, -1])


@dataclass
class ExtractResult:
    """Quad vertices on the input surface, quads oriented like the input, and what happened."""

    vertices: np.ndarray
    quads: np.ndarray
    report: dict = field(default_factory=dict)


def extract_quads(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> ExtractResult:
    """Quads of the integer grid of ``uv`` (m,3,2) on the triangle mesh (vertices, faces).

    The report counts: grid vertices found in faces / on edges / on mesh vertices (and those
    no quad uses), crossings and pieces of iso-lines, edges traced, open half-edges (traces
    that end without reaching a grid vertex: boundary not on an iso-line, inconsistent map),
    fold copies merged and digons removed, faces built, quads, non-quad cycles dropped, quads
    dropped for facing against the surface or sitting on non-manifold edges, open face walks,
    inconsistent iso-lines, flipped / degenerate triangles, cut / rotated / collapsed edges,
    the transitions' largest residual and how many exceed ``RESIDUAL_TOL``, cone vertices by
    their turn (a quarter turn: valence 3, three quarters: valence 5, half: valence 2 or 6),
    cones off the integer grid, and seconds per stage.
    """
    V, F, UV = _check_input(vertices, faces, uv)
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    topo = edge_topology(F)
    UV = _snap(UV)
    edges = _edge_transitions(F, UV, topo)
    nbr_face, nbr_rot, nbr_t = _neighbour_transitions(len(F), edges)
    fans = K.corner_fans(F, nbr_face, nbr_rot, nbr_t, UV, len(V))
    fan_index, fan_size, boundary, start_f, start_c, turns, gap = fans
    area = _signed_areas(UV)
    times["charts"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    nodes = _nodes(V, F, UV, area > AREA_TOL, edges, start_f, start_c, boundary)
    times["grid_vertices"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    charts = K.Charts(F, UV, area < -AREA_TOL, topo.face_edges, nbr_rot, nbr_t, fan_index, fan_size)
    edge_charts = K.EdgeCharts(edges["cf"], edges["cl"], edges["of"], edges["ol"])
    pa, pb, ka, kb, plen, piece_problems = K.pieces(charts, edge_charts, nodes["ids"])
    origin, head, nxt, trace_counts = _quad_edges(nodes, pa, pb, ka, kb, plen)
    times["edges"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    max_len = max(64, 4 * int(nodes["grid"].sum()) + 8)
    cycle_quads, cycles, non_quad, open_walks = K.face_cycles(head, nxt, origin, max_len)
    keep, dropped = manifold_quads(cycle_quads, nodes["position"], nodes["normal"])
    used, quads = np.unique(cycle_quads[keep], return_inverse=True)
    quads = quads.reshape(-1, 4).astype(np.int64)
    times["faces"] = time.perf_counter() - t0

    grid_kind = nodes["grid_kind"]
    report = {
        "grid_vertices_in_faces": int((grid_kind == 2).sum()),
        "grid_vertices_on_edges": int((grid_kind == 1).sum()),
        "grid_vertices_on_vertices": int((grid_kind == 0).sum()),
        "grid_vertices_unused": int(nodes["grid"].sum() - len(used)),
        "crossings": int(nodes["count"] - nodes["grid"].sum()),
        "pieces": int(len(pa)),
        "edges_traced": int((head >= 0).sum()) // 2,
        **trace_counts,
        "faces_built": int(cycles),
        "quads": int(len(quads)),
        "non_quad_cycles_dropped": int(non_quad),
        "quads_against_surface_dropped": dropped["quads_against_surface"],
        "quads_on_nonmanifold_edges_dropped": dropped["quads_on_nonmanifold_edges"],
        "quads_at_pinched_vertices_dropped": dropped["quads_at_pinched_vertices"],
        "open_face_walks": int(open_walks),
        "inconsistent_iso_lines": int(piece_problems),
        **_chart_report(area, edges, fan_index, boundary, turns, gap),
        "seconds": {k: round(v, 4) for k, v in times.items()},
    }
    return ExtractResult(vertices=nodes["position"][used], quads=quads, report=report)


def _quad_edges(nodes: dict, pa: np.ndarray, pb: np.ndarray, ka: np.ndarray, kb: np.ndarray,
                plen: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Half-edges of the quad edges traced over the pieces (p,) from grid node to grid node, with fold
    copies merged and digons removed: origin, head (-1 where dropped) and next, each (h,), and their counts."""
    origin, head, twin, key, net, open_traces = K.trace_half_edges(nodes["count"], nodes["grid"], pa, pb, ka, kb, plen)
    merged = _merge_fold_copies(origin, head, twin, key, net, nodes["cyclic"])
    nxt = K.link_next(nodes["count"], nodes["cyclic"], origin, head, twin, key)
    digons = 0
    while merged:
        removed = _remove_digons(head, twin, nxt)
        if not removed:
            break
        digons += removed
        nxt = K.link_next(nodes["count"], nodes["cyclic"], origin, head, twin, key)
    counts = {"open_half_edges": int(open_traces), "fold_copies_merged": int(merged), "digons_removed": int(digons)}
    return origin, head, nxt, counts


def _chart_report(area: np.ndarray, edges: dict, fan_index: np.ndarray, boundary: np.ndarray, turns: np.ndarray,
                  gap: np.ndarray) -> dict:
    """What the charts look like: flipped / degenerate triangles (area (m,)), cut / rotated / collapsed edges and
    the transitions' residuals, interior cones by turn (turns, gap (n,)) and corners outside any vertex fan."""
    interior = ~boundary
    return {
        "flipped_triangles": int((area < -AREA_TOL).sum()),
        "degenerate_triangles": int((np.abs(area) <= AREA_TOL).sum()),
        "cut_edges": int(edges["cut"].sum()),
        "rotated_edges": int((edges["r"] != 0).sum()),
        "collapsed_edges": int(edges["collapsed"].sum()),
        "transition_max_residual": float(edges["residual"].max(initial=0.0)),
        "transitions_over_tolerance": int((edges["residual"] > RESIDUAL_TOL).sum()),
        "cones_valence_3": int(((turns == 1) & interior).sum()),
        "cones_valence_5": int(((turns == 3) & interior).sum()),
        "cones_half_turn": int(((turns == 2) & interior).sum()),
        "cones_off_the_grid": int((gap > RESIDUAL_TOL).sum()),
        "nonmanifold_vertex_corners": int((fan_index < 0).sum()),
    }


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels on a tiny input, so that the first real
    extraction does not pay for it (10-30 s without numba's on-disk cache, about 1 s with it)."""
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    extract_quads(V, F, V[F][:, :, :2] * 2.0)


def _check_input(vertices, faces, uv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    UV = np.array(uv, dtype=np.float64)  # a copy: it is snapped and rewritten in place
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise MeshError("bad_shape", "Extraction needs vertices (n,3) and triangles (m,3).")
    if UV.shape != (len(F), 3, 2):
        raise MeshError("bad_uv", f"The parametrization must have shape ({len(F)}, 3, 2), got {UV.shape}.")
    if len(F) == 0:
        raise MeshError("no_faces", "The mesh has no triangles.")
    if F.min() < 0 or F.max() >= len(V):
        raise MeshError("bad_index", "A triangle refers to a vertex that does not exist.")
    if not (np.isfinite(V).all() and np.isfinite(UV).all()):
        raise MeshError("not_finite", "The vertices or the parametrization contain NaN or infinite values.")
    extent = np.floor(UV.max(1)) - np.ceil(UV.min(1)) + 1
    box_points = float(np.clip(extent, 0, None).prod(1).sum())
    if box_points > MAX_BOX_POINTS:
        raise MeshError(
            "too_many_quads",
            f"The parametrization's triangles span about {box_points:.3g} integer points (limit {MAX_BOX_POINTS:.0e}); "
            "use a larger target edge length.",
        )
    return V, F, UV


def _snap(UV: np.ndarray) -> np.ndarray:
    r = np.round(UV)
    return np.where(np.abs(UV - r) <= SNAP_TOL, r, UV)


def _rot(r: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """R^r applied row-wise to (k,2) vectors."""
    c, s = _COS[r % 4], _SIN[r % 4]
    return np.stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]], axis=1)


def _local_edge_index(F: np.ndarray, face_edges: np.ndarray, ne: int) -> np.ndarray:
    """(E,2): local index (0..2) of each edge in its slot-0 face (the one running it low->high,
    as core.mesh.edge_topology orders them) and in its slot-1 face."""
    m = len(F)
    a, b = F.ravel(), F[:, [1, 2, 0]].ravel()
    out = np.zeros((ne, 2), np.int64)
    out[face_edges.ravel(), (a > b).astype(np.int64)] = np.tile(np.arange(3), m)
    return out


def _edge_transitions(F: np.ndarray, UV: np.ndarray, topo: dict) -> dict:
    """Per edge: canonical face cf (corner cl starts its run of the edge), the other face of
    (-1 on the boundary, corner ol starts its run), and the transition (r, t) from cf to of."""
    ef = topo.edge_faces
    ne = len(ef)
    uses = np.bincount(topo.face_edges.ravel(), minlength=ne)
    if (uses > 2).any():
        raise MeshError("non_manifold", "Extraction needs a manifold mesh; an edge has more than two triangles.")
    if ((uses == 2) & (ef < 0).any(1)).any():
        raise MeshError("not_oriented", "Extraction needs consistently oriented triangles; two neighbours disagree.")
    local = _local_edge_index(F, topo.face_edges, ne)
    first = np.where(ef[:, 0] >= 0, 0, 1)
    cf = ef[np.arange(ne), first]
    cl = local[np.arange(ne), first]
    of = np.where(first == 0, ef[:, 1], -1)
    r = np.zeros(ne, np.int64)
    t = np.zeros((ne, 2), np.int64)
    residual = np.zeros(ne)
    ol = np.zeros(ne, np.int64)
    inner = np.nonzero(of >= 0)[0]
    if len(inner):
        g = of[inner]
        ol[inner] = local[inner, 1]
        af, bf = UV[cf[inner], cl[inner]], UV[cf[inner], (cl[inner] + 1) % 3]
        bg, ag = UV[g, ol[inner]], UV[g, (ol[inner] + 1) % 3]  # g runs the edge the other way
        df, dg = bf - af, bg - ag
        err = np.stack([((dg - _rot(np.full(len(g), k), df)) ** 2).sum(1) for k in range(4)], 1)
        rr = np.argmin(err, axis=1)
        ra, rb = ag - _rot(rr, af), bg - _rot(rr, bf)
        tt = np.round(0.5 * (ra + rb))
        r[inner] = rr
        t[inner] = tt.astype(np.int64)
        residual[inner] = np.maximum(np.abs(ra - tt).max(1), np.abs(rb - tt).max(1))
    cut = (of >= 0) & ((r != 0) | (t != 0).any(1))
    collapsed = (UV[cf, cl] == UV[cf, (cl + 1) % 3]).all(1)
    return {"cf": cf, "cl": cl, "of": of, "ol": ol, "r": r, "t": t, "residual": residual, "cut": cut,
            "collapsed": collapsed}


def _neighbour_transitions(m: int, edges: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per (face, local edge): the face across, and the transition from this chart to its chart."""
    nbr_face = np.full((m, 3), -1, np.int64)
    nbr_rot = np.zeros((m, 3), np.int64)
    nbr_t = np.zeros((m, 3, 2), np.int64)
    cf, cl, of, ol, r, t = (edges[k] for k in ("cf", "cl", "of", "ol", "r", "t"))
    inner = of >= 0
    nbr_face[cf[inner], cl[inner]] = of[inner]
    nbr_rot[cf[inner], cl[inner]] = r[inner]
    nbr_t[cf[inner], cl[inner]] = t[inner]
    r_inv = (4 - r[inner]) % 4
    nbr_face[of[inner], ol[inner]] = cf[inner]
    nbr_rot[of[inner], ol[inner]] = r_inv
    nbr_t[of[inner], ol[inner]] = -_rot(r_inv, t[inner])
    return nbr_face, nbr_rot, nbr_t


def _signed_areas(UV: np.ndarray) -> np.ndarray:
    a, b = UV[:, 1] - UV[:, 0], UV[:, 2] - UV[:, 0]
    return 0.5 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def _nodes(V, F, UV, valid, edges, start_f, start_c, boundary) -> dict:
    """Vertex, edge and face nodes: their global ids (:class:`extract_kernels.NodeIds`), and per node
    the grid flag, 3D position, surface normal and cyclic flag."""
    nv = len(V)
    has = start_f >= 0
    u = np.zeros((nv, 2))
    u[has] = UV[start_f[has], start_c[has]]
    s_int, t_int = has & (u[:, 0] == np.floor(u[:, 0])), has & (u[:, 1] == np.floor(u[:, 1]))
    vids = np.nonzero(s_int | t_int)[0]
    vnode = np.full(nv, -1, np.int64)
    vnode[vids] = np.arange(len(vids))

    en_start, en_s, en_t, en_lam = K.edge_nodes(UV, edges["cf"], edges["cl"], EPS)
    en_edge = np.repeat(np.arange(len(edges["cf"])), np.diff(en_start))
    cf, cl = edges["cf"][en_edge], edges["cl"][en_edge]
    pa, pb = V[F[cf, cl]], V[F[cf, (cl + 1) % 3]]
    en_pos = pa + en_lam[:, None] * (pb - pa)

    fn_start, fn_pts = K.face_nodes(UV, valid, EPS)
    fn_face = np.repeat(np.arange(len(F)), np.diff(fn_start))
    fn_pos = _barycentric_points(V, F, UV, fn_face, fn_pts.astype(np.float64))

    grid = np.concatenate([s_int[vids] & t_int[vids], (en_s != K.SENTINEL) & (en_t != K.SENTINEL), np.ones(len(fn_face), bool)])
    kind = np.concatenate([np.zeros(len(vids), np.int8), np.ones(len(en_s), np.int8), np.full(len(fn_face), 2, np.int8)])
    cyclic = np.concatenate([~boundary[vids], edges["of"][en_edge] >= 0, np.ones(len(fn_face), bool)])
    position = np.concatenate([V[vids], en_pos, fn_pos])
    normal = surface_normals(V, F, vids, np.stack([cf, edges["of"][en_edge]], 1), fn_face)
    ids = K.NodeIds(vnode, en_start, en_s, en_t, en_lam, len(vids), fn_start, fn_pts, len(vids) + len(en_s))
    return {
        "ids": ids, "count": len(grid), "grid": grid, "cyclic": cyclic, "position": position, "normal": normal,
        "grid_kind": kind[grid],
    }


def _merge_fold_copies(origin, head, twin, key, net, cyclic) -> int:
    """Contract traces of (about) zero uv length: they join two copies of one integer point that
    a fold-over shows twice. The merged vertex's half-edges are spliced in counter-clockwise
    order (the usual edge contraction); ``origin``, ``head`` and ``key`` are updated in place
    (keys of merged vertices become their new positions). Returns the number of merges.
    """
    short = np.nonzero((head >= 0) & (np.abs(net) < 0.5))[0]
    short = short[(short < twin[short]) & cyclic[origin[short]] & cyclic[head[short]]]
    if len(short) == 0:
        return 0
    parent: dict[int, int] = {}

    def find(x: int) -> int:
        while parent.get(x, x) != x:
            x = parent[x]
        return x

    touched = np.unique(np.concatenate([origin[short], head[short]]))
    slots = np.nonzero(np.isin(origin, touched) & (head >= 0))[0]
    ring: dict[int, list[int]] = {int(x): [] for x in touched}
    for s_ in slots[np.lexsort((key[slots], origin[slots]))]:
        ring[int(origin[s_])].append(int(s_))
    merges = 0
    for h in short.tolist():
        t = int(twin[h])
        x, z = find(int(origin[h])), find(int(head[h]))
        if head[h] < 0:
            continue
        rx = ring[x]
        if x == z:  # both copies already merged: the trace is a loop, drop it
            rx.remove(h)
            rx.remove(t)
        else:
            rz = ring.pop(z)
            i, j = rx.index(h), rz.index(t)
            ring[x] = rx[:i] + rz[j + 1:] + rz[:j] + rx[i + 1:]
            parent[z] = x
            merges += 1
        head[h] = head[t] = -1
    for x, members in ring.items():
        for i, s_ in enumerate(members):
            origin[s_] = x
            key[s_] = float(i)
    alive = head >= 0
    head[alive] = origin[twin[alive]]
    return merges


def _remove_digons(head, twin, nxt) -> int:
    """Faces of two edges (left behind when merging fold copies joins two edges to the same
    neighbour): keep one edge, re-pairing the outer half-edges as twins. In place; returns
    the number removed."""
    h = np.nonzero((head >= 0) & (nxt >= 0))[0]
    h = h[(nxt[nxt[h]] == h) & (nxt[h] != h)]
    done = 0
    for h1 in h.tolist():
        t2 = int(nxt[h1])
        if head[h1] < 0 or head[t2] < 0:
            continue
        t1, h2 = int(twin[h1]), int(twin[t2])
        if t1 == t2:
            continue
        head[h1] = head[t2] = -1
        twin[t1], twin[h2] = h2, t1
        done += 1
    return done


def _barycentric_points(V, F, UV, face, pts) -> np.ndarray:
    """3D points of uv points ``pts`` inside triangles ``face`` by barycentric interpolation."""
    if len(face) == 0:
        return np.zeros((0, 3))
    u0, u1, u2 = UV[face, 0], UV[face, 1], UV[face, 2]
    e1, e2, d = u1 - u0, u2 - u0, pts - u0
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    w1 = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / det
    w2 = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / det
    w0 = 1.0 - w1 - w2
    return w0[:, None] * V[F[face, 0]] + w1[:, None] * V[F[face, 1]] + w2[:, None] * V[F[face, 2]]
