"""Last step of the extraction: keep only quads that form a manifold, consistently oriented mesh.

Where the integer-grid map is locally injective every walked 4-cycle is a correct quad and
nothing here changes the result. Where it is not (pleats, exploding charts) the walk can
produce a quad twice, once per orientation, edges shared by three quads, or vertices where
separate fans meet; such quads are dropped and counted, so the caller always gets a
manifold, consistently oriented mesh plus an honest report.
"""
from __future__ import annotations

import numpy as np


def surface_normals(V: np.ndarray, F: np.ndarray, vertex_ids: np.ndarray, edge_faces: np.ndarray,
                    face_ids: np.ndarray) -> np.ndarray:
    """Unit normals of the input surface at vertex, edge and face nodes (in that order).

    ``edge_faces`` (k,2) holds the one or two faces of each edge node (-1 where absent).
    """
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    vn = np.zeros((len(V), 3))
    for c in range(3):
        np.add.at(vn, F[:, c], fn)
    en = fn[edge_faces[:, 0]] + np.where(edge_faces[:, 1:] >= 0, fn[edge_faces[:, 1]], 0.0)
    n = np.concatenate([vn[vertex_ids], en, fn[face_ids]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def manifold_quads(quads: np.ndarray, positions: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, dict]:
    """Mask of the quads to keep, and counts of the dropped ones.

    Repeatedly: find the quads on a directed edge used twice or an edge used thrice; drop
    those of them whose normal points against the surface (the backs of folded-over regions)
    or, if none does, all of them; when no such edge is left, drop the quads of all but the
    largest fan at vertices where several fans meet. A quad that faces the wrong way but
    conflicts with nothing (a twisted quad near a cone) is kept.
    """
    keep = np.ones(len(quads), bool)
    counts = {"quads_against_surface": 0, "quads_on_nonmanifold_edges": 0, "quads_at_pinched_vertices": 0}
    if len(quads) == 0:
        return keep, counts
    p = positions[quads]
    qn = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    against = (qn * normals[quads].sum(1)).sum(1) <= 0
    n = np.int64(quads.max() + 1)
    for _ in range(16):
        idx = np.nonzero(keep)[0]
        q = quads[idx]
        a, b = q.ravel(), np.roll(q, -1, axis=1).ravel()
        _, d_inv, d_cnt = np.unique(a * n + b, return_inverse=True, return_counts=True)
        _, u_inv, u_cnt = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_inverse=True, return_counts=True)
        conflict = ((d_cnt[d_inv] > 1) | (u_cnt[u_inv] > 2)).reshape(-1, 4).any(1)
        if conflict.any():
            wrong_way = conflict & against[idx]
            if wrong_way.any():
                keep[idx[wrong_way]] = False
                counts["quads_against_surface"] += int(wrong_way.sum())
            else:
                keep[idx[conflict]] = False
                counts["quads_on_nonmanifold_edges"] += int(conflict.sum())
            continue
        pinched = _minor_fans(q, n)
        if not pinched.any():
            break
        keep[idx[pinched]] = False
        counts["quads_at_pinched_vertices"] += int(pinched.sum())
    return keep, counts


def _minor_fans(quads: np.ndarray, n: np.int64) -> np.ndarray:
    """Quads in a fan other than the largest at a vertex with several fans (a pinch point).

    Corners at one vertex are in one fan when linked through quads sharing an edge there.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    v = quads.ravel()
    corner = np.arange(v.size)
    keys = np.concatenate([v * n + np.roll(quads, -1, 1).ravel(), v * n + np.roll(quads, 1, 1).ravel()])
    ids = np.concatenate([corner, corner])
    order = np.argsort(keys, kind="stable")
    keys, ids = keys[order], ids[order]
    same = keys[1:] == keys[:-1]
    graph = sp.coo_matrix((np.ones(int(same.sum())), (ids[:-1][same], ids[1:][same])), shape=(v.size, v.size))
    _, fan = connected_components(graph, directed=False)
    fans, fan_of_corner, size = np.unique(fan, return_inverse=True, return_counts=True)
    per_vertex = np.bincount(v[np.unique(fan, return_index=True)[1]], minlength=int(n))
    pinched = per_vertex[v] > 1
    if not pinched.any():
        return np.zeros(len(quads), bool)
    # at a pinched vertex keep the fan with most corners, drop the quads of the others
    largest = np.zeros(int(n), np.int64)
    np.maximum.at(largest, v, size[fan_of_corner])
    minor = pinched & (size[fan_of_corner] < largest[v])
    ties = pinched & ~minor
    # among equally large fans keep the one with the smallest label
    first = np.full(int(n), np.iinfo(np.int64).max)
    np.minimum.at(first, v[ties], fan[ties])
    minor |= ties & (fan != first[v])
    return minor.reshape(-1, 4).any(1)
