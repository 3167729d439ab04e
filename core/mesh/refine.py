"""Midpoint subdivision of a triangle mesh: the same surface with four times the triangles.

A coarse input (a CAD exporter's fans of long triangles, a capsule whose side is one band) can leave
the parametrization too few vertices to place cones and iso-lines; split 4-to-1, the surface is
unchanged (each new vertex is an edge midpoint), so quads made on it lie on the input.
"""
from __future__ import annotations

import numpy as np

from core.mesh.trimesh import unique_pairs


def midpoint_subdivide(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each triangle (a, b, c) split at its edge midpoints into four, oriented like it.

    Inputs: ``vertices`` (n,3), ``faces`` (m,3). Outputs: vertices (n + e, 3) (the input's, then one per
    edge), faces (4m, 3), and per new face its parent face (4m,): faces 4f..4f+3 come from face f.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    corners = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)  # edge k of a face joins corners k, k+1
    edges, edge_of = unique_pairs(np.sort(corners, axis=1), return_inverse=True)
    mid = len(V) + edge_of.reshape(-1, 3)  # mid[f, k]: the midpoint of edge k of face f
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
    children = np.stack([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1),
                         np.stack([ab, bc, ca], 1)], axis=1).reshape(-1, 3)
    new_vertices = np.vstack([V, 0.5 * (V[edges[:, 0]] + V[edges[:, 1]])])
    return new_vertices, children, np.repeat(np.arange(len(F)), 4)
