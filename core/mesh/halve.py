"""The half of a triangle mesh on the positive side of a plane, cut exactly along the plane.

Vertices within :data:`SNAP_EDGE_SHARE` of the median edge length of the plane are first moved onto
it, so that the cut makes no slivers. Faces wholly on the positive side are kept, faces wholly on the
negative side dropped, and faces that cross the plane are clipped (Sutherland–Hodgman against the
half-space) and fanned into triangles; a crossed edge gets one new vertex, shared by its two faces, so
the half is as watertight as the mesh and its new boundary lies exactly on the plane.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import MeshError
from core.mesh.mirror_plane import MirrorPlane
from core.mesh.trimesh import TriMesh, median_edge_length

#: vertices this close to the plane (share of the median edge length) are moved onto it before the cut
SNAP_EDGE_SHARE = 0.2


@dataclass
class HalfMesh:
    """The half mesh, for each of its faces the face of the whole mesh it was cut from, and for each of its
    vertices the whole mesh's vertex (-1 for a vertex the cut made)."""

    mesh: TriMesh
    parent_face: np.ndarray  # (m',) ids into the whole mesh's faces
    source_vertex: np.ndarray  # (n',) ids into the whole mesh's vertices, or -1


def cut_at_plane(mesh: TriMesh, plane: MirrorPlane, also_snap: np.ndarray | None = None) -> HalfMesh:
    """The part of ``mesh`` where ``plane.signed_distance`` ≥ 0.

    Inputs: ``mesh`` (n vertices, m faces), ``plane``, ``also_snap`` (k,) ids of further vertices to
    move onto the plane. Outputs: a :class:`HalfMesh`, the vertices near the plane snapped onto it.
    MeshError('no_symmetric_half') when nothing is left on that side.
    """
    V = np.array(mesh.vertices, np.float64)
    F = np.asarray(mesh.faces, np.int64)
    d = plane.signed_distance(V)
    snap = np.abs(d) <= SNAP_EDGE_SHARE * median_edge_length(V, F)
    if also_snap is not None:
        snap[np.asarray(also_snap, np.int64)] = True
    V[snap] -= d[snap, None] * plane.normal
    d[snap] = 0.0
    side = np.sign(d)[F]  # (m,3) in {-1, 0, 1}
    kept = (side >= 0).all(axis=1) & (side > 0).any(axis=1)
    crossing = np.nonzero((side > 0).any(axis=1) & (side < 0).any(axis=1))[0]

    new_points: list[np.ndarray] = []
    edge_point: dict[tuple[int, int], int] = {}

    def point_on(a: int, b: int) -> int:
        key = (a, b) if a < b else (b, a)
        if key not in edge_point:
            t = d[key[0]] / (d[key[0]] - d[key[1]])
            edge_point[key] = len(V) + len(new_points)
            new_points.append(V[key[0]] + t * (V[key[1]] - V[key[0]]))
        return edge_point[key]

    clipped_faces: list[list[int]] = []
    clipped_parent: list[int] = []
    for f in crossing.tolist():
        polygon: list[int] = []
        for i in range(3):
            a, b = int(F[f, i]), int(F[f, (i + 1) % 3])
            if d[a] >= 0:
                polygon.append(a)
            if d[a] * d[b] < 0:
                polygon.append(point_on(a, b))
        for k in range(1, len(polygon) - 1):
            clipped_faces.append([polygon[0], polygon[k], polygon[k + 1]])
            clipped_parent.append(f)

    faces = np.concatenate([F[kept], np.asarray(clipped_faces, np.int64).reshape(-1, 3)])
    parent = np.concatenate([np.nonzero(kept)[0], np.asarray(clipped_parent, np.int64)])
    if len(faces) == 0:
        raise MeshError("no_symmetric_half", "The mirror plane leaves no surface on its positive side to quadrangulate.")
    vertices = np.concatenate([V, np.asarray(new_points, np.float64).reshape(-1, 3)])
    used, faces = np.unique(faces, return_inverse=True)
    half = TriMesh(vertices[used], faces.reshape(-1, 3).astype(np.int64), dict(mesh.report))
    return HalfMesh(half, parent, np.where(used < len(V), used, -1))
