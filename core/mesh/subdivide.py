"""Catmull–Clark subdivision of quad meshes, closed or with boundary (vectorised)."""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix

from core.mesh.trimesh import unique_pairs


def catmull_clark(vertices: np.ndarray, quads: np.ndarray, steps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Subdivide ``steps`` times. Every quad becomes four; vertex order is kept.

    New vertex layout per step: original vertices, then one per edge, then one per face.
    Boundary edges use midpoints and boundary vertices the cubic B-spline rule
    (3/4 P + 1/8 (a + b)), so open borders stay smooth curves; corners stay fixed.
    """
    V = np.asarray(vertices, dtype=np.float64)
    Q = np.asarray(quads, dtype=np.int64)
    for _ in range(steps):
        V, Q = _step(V, Q)
    return V, Q


def _step(V: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n, k = len(V), len(Q)
    face_pts = V[Q].mean(axis=1)

    half = np.stack([Q, np.roll(Q, -1, axis=1)], axis=2).reshape(-1, 2)  # edge c -> c+1 of each quad
    und = np.sort(half, axis=1)
    edges, edge_id = unique_pairs(und, return_inverse=True)
    edge_id = edge_id.reshape(-1)
    E = len(edges)
    face_of_half = np.repeat(np.arange(k), 4)
    faces_per_edge = np.bincount(edge_id, minlength=E)
    boundary_edge = faces_per_edge == 1

    mid = 0.5 * (V[edges[:, 0]] + V[edges[:, 1]])
    face_sum = np.zeros((E, 3))
    np.add.at(face_sum, edge_id, face_pts[face_of_half])
    edge_pts = np.where(
        boundary_edge[:, None],
        mid,
        (V[edges[:, 0]] + V[edges[:, 1]] + face_sum) / np.maximum(2 + faces_per_edge, 1)[:, None],
    )

    # interior vertex rule: (F + 2R + (val-3) P) / val
    val = np.bincount(edges.ravel(), minlength=n).astype(np.float64)
    incident_faces = coo_matrix((np.ones(4 * k), (Q.ravel(), np.repeat(np.arange(k), 4))), shape=(n, k)).tocsr()
    nf = np.asarray(incident_faces.sum(axis=1)).ravel()
    F = (incident_faces @ face_pts) / np.maximum(nf, 1)[:, None]
    R_sum = np.zeros((n, 3))
    np.add.at(R_sum, edges[:, 0], mid)
    np.add.at(R_sum, edges[:, 1], mid)
    R = R_sum / np.maximum(val, 1)[:, None]
    safe_val = np.maximum(val, 3)[:, None]
    new_v = (F + 2 * R + (safe_val - 3) * V) / safe_val

    # boundary vertex rule
    bnd_edges = edges[boundary_edge]
    on_boundary = np.zeros(n, dtype=bool)
    on_boundary[bnd_edges.ravel()] = True
    nb_sum = np.zeros((n, 3))
    np.add.at(nb_sum, bnd_edges[:, 0], V[bnd_edges[:, 1]])
    np.add.at(nb_sum, bnd_edges[:, 1], V[bnd_edges[:, 0]])
    nb_count = np.bincount(bnd_edges.ravel(), minlength=n)
    # corners (a boundary vertex of a single face) and non-simple boundary vertices stay put
    corner = on_boundary & ((nb_count != 2) | (val == 2))
    smooth_bnd = on_boundary & ~corner
    new_v[smooth_bnd] = 0.75 * V[smooth_bnd] + 0.125 * nb_sum[smooth_bnd]
    new_v[corner] = V[corner]

    out_V = np.concatenate([new_v, edge_pts, face_pts])
    e = (n + edge_id).reshape(k, 4)  # e[:, c] is the point on edge c -> c+1
    f = n + E + np.arange(k)
    quads = [np.stack([Q[:, c], e[:, c], f, e[:, (c - 1) % 4]], axis=1) for c in range(4)]
    out_Q = np.stack(quads, axis=1).reshape(-1, 4)
    return out_V, out_Q
