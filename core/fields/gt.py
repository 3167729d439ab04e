"""Ground-truth frame field of a triangle mesh from an expert quad mesh (paper §3.1).

For each triangle's barycenter: closest point c on the quad mesh Q, the quad
(q0 q1 q2 q3) containing it, its distances d1..d4 to the lines of the edges e1 = q0q1,
e2 = q1q2, e3 = q3q2 (reversed), e4 = q0q3 (reversed), and

    u = d3/(d1+d3) e1 + d1/(d1+d3) e3,   v = d4/(d2+d4) e2 + d2/(d2+d4) e4,

projected into the triangle's tangent plane. Near an edge, the frame is that
edge; in between it blends linearly, so the field's lengths are Q's edge lengths.
"""
from __future__ import annotations

import igl
import numpy as np

from core.fields.frame_field import FrameField
from core.mesh import face_frames
from core.mesh.quadmesh import triangulate_quads


def _line_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from p to the line through a and b (rows)."""
    ab = b - a
    t = ((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def quad_frames_at(points: np.ndarray, quad_vertices: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """§3.1 frames (u, v) at arbitrary points: closest point on Q, then the edge blend.

    Returns (u, v, quad index) with u, v in world space (not yet projected).
    """
    tris = triangulate_quads(quads)
    _, tri_index, closest = igl.point_mesh_squared_distance(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(quad_vertices, dtype=np.float64),
        np.ascontiguousarray(tris, dtype=np.int64),
    )
    qi = np.asarray(tri_index, dtype=np.int64) // 2
    q = quad_vertices[quads[qi]]  # (m,4,3)
    q0, q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    e1, e2, e3, e4 = q1 - q0, q2 - q1, q2 - q3, q3 - q0
    d1 = _line_distance(closest, q0, q1)
    d2 = _line_distance(closest, q1, q2)
    d3 = _line_distance(closest, q3, q2)
    d4 = _line_distance(closest, q0, q3)
    s13 = np.maximum(d1 + d3, 1e-300)[:, None]
    s24 = np.maximum(d2 + d4, 1e-300)[:, None]
    u = (d3[:, None] / s13) * e1 + (d1[:, None] / s13) * e3
    v = (d4[:, None] / s24) * e2 + (d2[:, None] / s24) * e4
    return u, v, qi


def gt_field(tri_vertices: np.ndarray, tri_faces: np.ndarray, quad_vertices: np.ndarray, quads: np.ndarray) -> FrameField:
    """Ground-truth FrameField on the triangles of T from the quad mesh Q."""
    frames = face_frames(np.asarray(tri_vertices, float), np.asarray(tri_faces, np.int64))
    u, v, _ = quad_frames_at(frames.p, np.asarray(quad_vertices, float), np.asarray(quads, np.int64))
    return FrameField.from_world(frames, u, v)
