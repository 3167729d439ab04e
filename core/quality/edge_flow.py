"""Structure of a quad mesh against an expert quad mesh of the same surface (DESIGN.md metrics)."""
from __future__ import annotations

import numpy as np

from core.fields.frame_field import line_angle_deg
from core.fields.gt import quad_frames_at
from core.mesh.quadmesh import irregular_vertices, quad_edges


def edge_flow_angles(vertices: np.ndarray, quads: np.ndarray, ref_vertices: np.ndarray, ref_quads: np.ndarray) -> np.ndarray:
    """Per output edge: angle (degrees) to the nearer of the §3.1 GT directions u, v at its midpoint.

    The edge and both directions are projected into the tangent plane spanned by u and v.
    """
    edges, _ = quad_edges(quads)
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    u, v, _ = quad_frames_at(0.5 * (a + b), ref_vertices, ref_quads)
    n = np.cross(u, v)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    tangent = lambda x: x - (x * n).sum(1, keepdims=True) * n
    d = tangent(b - a)
    return np.minimum(line_angle_deg(d, tangent(u)), line_angle_deg(d, tangent(v)))


def structure_report(vertices: np.ndarray, quads: np.ndarray, ref_vertices: np.ndarray, ref_quads: np.ndarray) -> dict:
    """Edge-flow alignment (mean, median, 90th percentile) and irregular-vertex counts of both meshes."""
    angles = edge_flow_angles(vertices, quads, ref_vertices, ref_quads)
    ours = irregular_vertices(quads, len(vertices))
    ref = irregular_vertices(ref_quads, len(ref_vertices))
    return {
        "edge_angle_mean_deg": float(angles.mean()),
        "edge_angle_median_deg": float(np.median(angles)),
        "edge_angle_p90_deg": float(np.percentile(angles, 90)),
        "irregular_vertices": int(sum(len(x) for x in ours.values())),
        "irregular_by_valence": {int(k): int(len(x)) for k, x in ours.items()},
        "reference_irregular_vertices": int(sum(len(x) for x in ref.values())),
        "reference_irregular_by_valence": {int(k): int(len(x)) for k, x in ref.items()},
    }
