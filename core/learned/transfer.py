"""A frame field on a coarse source mesh carried to the faces of a finer (or other) target mesh.

The network infers on a resample of the input at its own resolution; this module gives each input
face a frame: the direction from the nearest source face, turned onto the target face's plane, and
the size interpolated across the source mesh.
"""
from __future__ import annotations

import numpy as np

from core.fields.frame_field import FrameField
from core.fields.frame_matrices import MIN_SINE
from core.mesh import TriMesh, face_frames
from core.mesh.rotation import turned_onto
from core.mesh.trimesh import FaceFrames

#: a source face whose normal is this far from the target face's does not give it its frame ...
TRANSFER_MAX_TURN_DEG = 60.0
#: ... when one of this many nearest source faces faces the same way
TRANSFER_CANDIDATES = 16


def transfer(src_vertices: np.ndarray, src_faces: np.ndarray, u: np.ndarray, v: np.ndarray, mesh: TriMesh) -> FrameField:
    """Per-face world vectors (u, v) on a source mesh -> a FrameField on ``mesh``.

    Inputs: ``src_vertices`` (n, 3), ``src_faces`` (m, 3), ``u`` and ``v`` (m, 3) world vectors in
    the source faces' planes; ``mesh`` the target.

    - **Direction:** each target face takes the frame of its closest source face, turned from that
      face's plane onto its own (:func:`core.mesh.rotation.turned_onto`; a projection would shorten
      it on tilted faces). Where the closest source face faces another way (more than
      :data:`TRANSFER_MAX_TURN_DEG` off: across a thin part such as a finger, whose coarse resample
      lies a little off the fine surface), the nearest of the :data:`TRANSFER_CANDIDATES` source faces
      (by centroid) that faces the same way gives the frame instead.
    - **Size:** the frame is scaled to the source's size interpolated at the target face's closest
      point (:func:`interpolated_log_sizes`). Piecewise-constant sizes, one per coarse face, would
      give every fine face under a small-framed coarse face (fingers, toes, the face) that small
      size, and the quads (Σ area / size²) would come out too many.
    """
    import igl

    frames = mesh.frames
    src_vertices = np.ascontiguousarray(src_vertices, np.float64)
    src_faces = np.ascontiguousarray(src_faces, np.int64)
    _, idx, closest = igl.point_mesh_squared_distance(np.ascontiguousarray(frames.p), src_vertices, src_faces)
    idx, closest = np.asarray(idx, np.int64), np.array(closest, np.float64)
    src = face_frames(src_vertices, src_faces)
    replaced = _same_facing(src, frames, idx)
    closest[replaced] = frames.p[replaced]  # the replacement face's point nearest to it, up to clamping
    n_src = src.n[idx]
    u_t, v_t = turned_onto(u[idx], n_src, frames.n), turned_onto(v[idx], n_src, frames.n)
    log_size = _log_sizes(u, v)
    scale = np.exp(interpolated_log_sizes(src_vertices, src_faces, src.area, log_size, idx, closest) - log_size[idx])
    return FrameField.from_world(frames, u_t * scale[:, None], v_t * scale[:, None])


def _same_facing(src: FaceFrames, target: FaceFrames, idx: np.ndarray) -> np.ndarray:
    """Replace, in place, each ``idx`` whose source face turns away from its target face by a near one
    that faces the same way; returns the target faces whose source face was replaced."""
    from scipy.spatial import cKDTree

    min_cos = np.cos(np.radians(TRANSFER_MAX_TURN_DEG))
    turned = np.nonzero((src.n[idx] * target.n).sum(axis=1) < min_cos)[0]
    if len(turned) == 0:
        return turned
    k = min(TRANSFER_CANDIDATES, len(src.n))
    _, near = cKDTree(src.p).query(target.p[turned], k=k)
    near = np.asarray(near, np.int64).reshape(len(turned), k)
    agrees = (src.n[near] * target.n[turned][:, None, :]).sum(axis=2) >= min_cos
    found = agrees.any(axis=1)
    idx[turned[found]] = near[found, np.argmax(agrees[found], axis=1)]
    return turned[found]


def _log_sizes(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(m,) log of each frame's size: the square root of its area as the quadrangulator reads it.

    That is |u × v|, except for a frame whose sine is below ``core.fields.frame_matrices.MIN_SINE``:
    there ``frame_matrices`` turns v square to u, so the area is |u| |v| (its area as given would be
    almost nothing, and would shrink the sizes interpolated around it). Floored far below the median.
    """
    lengths = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1)
    area = np.linalg.norm(np.cross(u, v), axis=1)
    area = np.where(area >= MIN_SINE * lengths, area, lengths)
    floor = 1e-12 * max(float(np.median(area)), 1e-300)
    return 0.5 * np.log(np.maximum(area, floor))


def interpolated_log_sizes(
    vertices: np.ndarray, faces: np.ndarray, face_area: np.ndarray, log_size: np.ndarray, idx: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Log frame size of the source at ``points`` (k, 3), each on (or near) source face ``idx`` (k,).

    Inputs: the source mesh (``vertices`` (n, 3), ``faces`` (m, 3), ``face_area`` (m,)) and its
    frames' ``log_size`` (m,). The faces' log sizes are averaged onto the vertices (weighted by face
    area) and interpolated linearly over face ``idx`` by the point's barycentric coordinates
    (clamped to the face).
    """
    import igl

    corners = faces.ravel()
    weight = np.repeat(face_area, 3)
    at_vertex = np.bincount(corners, weights=weight * np.repeat(log_size, 3), minlength=len(vertices))
    at_vertex /= np.maximum(np.bincount(corners, weights=weight, minlength=len(vertices)), 1e-300)
    tri = faces[idx]
    bary = igl.barycentric_coordinates(np.ascontiguousarray(points), *(np.ascontiguousarray(vertices[tri[:, i]]) for i in range(3)))
    bary = np.clip(np.nan_to_num(np.asarray(bary, np.float64), nan=1.0 / 3.0), 0.0, None)
    total = bary.sum(axis=1, keepdims=True)
    bary = np.where(total > 0, bary / np.maximum(total, 1e-300), 1.0 / 3.0)
    return (bary * at_vertex[tri]).sum(axis=1)
