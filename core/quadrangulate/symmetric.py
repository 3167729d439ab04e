"""An exactly mirror-symmetric quad mesh: quadrangulate one half, then mirror it and weld along the plane.

The mesh is cut at the plane (:func:`core.mesh.halve.cut_at_plane`), so the half's new boundary lies
on the plane. The quadrangulator puts every boundary on an integer iso-line and snaps the frames of
boundary faces to it, so the half's quads meet the plane in a row of edges. Those edges' vertices are
put exactly on the plane and shared by the mirror image (each quad reflected, its corners reversed to
keep the orientation), so every vertex has its mirror image among the vertices and every quad its
mirror quad; a vertex on the plane is its own image, with twice its valence in the half.
"""
from __future__ import annotations

import time

import numpy as np

from core.errors import MeshError
from core.fields.frame_field import FrameField
from core.fields.mirror import restricted
from core.mesh.halve import cut_at_plane, median_edge_length
from core.mesh.mirror_plane import MirrorPlane
from core.mesh.quadmesh import boundary_vertices, irregular_vertices, topology_report
from core.mesh.trimesh import TriMesh
from core.quadrangulate import QuadResult, quadrangulate

#: boundary vertices of the half this close to the plane (share of the median quad edge) are welded
WELD_EDGE_SHARE = 0.25


def mirror_weld(vertices: np.ndarray, quads: np.ndarray, plane: MirrorPlane) -> tuple[np.ndarray, np.ndarray, int]:
    """The half quad mesh and its mirror image, sharing the half's boundary vertices on the plane.

    Inputs: vertices (k,3), quads (q,4) of the half. Outputs: vertices (k',3), quads (2q,4), and
    the number of welded vertices. MeshError('symmetry_failed') when the halves do not join into a
    manifold, consistently oriented mesh along the plane.
    """
    V = np.array(vertices, np.float64)
    Q = np.asarray(quads, np.int64)
    d = plane.signed_distance(V)
    on_plane = boundary_vertices(Q, len(V)) & (np.abs(d) <= WELD_EDGE_SHARE * median_edge_length(V, Q))
    V[on_plane] -= d[on_plane, None] * plane.normal
    image = np.arange(len(V))
    off = np.nonzero(~on_plane)[0]
    image[off] = len(V) + np.arange(len(off))
    vertices_out = np.concatenate([V, plane.reflect(V[off])])
    quads_out = np.concatenate([Q, image[Q][:, ::-1]])
    half, whole = topology_report(Q, len(V)), topology_report(quads_out, len(vertices_out))
    plane_edges = (on_plane[Q] & on_plane[np.roll(Q, -1, axis=1)]).sum()
    if not (whole["manifold_edges"] and whole["consistently_oriented"]) or whole["boundary_edges"] != 2 * (half["boundary_edges"] - plane_edges):
        raise MeshError("symmetry_failed", "The half's quads do not meet the mirror plane in a row of edges, so the two halves "
                                           "cannot be welded into one mesh.")
    return vertices_out, quads_out, int(on_plane.sum())


def quadrangulate_symmetric(
    mesh: TriMesh,
    field: FrameField,
    plane: MirrorPlane,
    *,
    scale: float | None = None,
    target_faces: int | None = None,
    time_limit: float | None = None,
) -> QuadResult:
    """The quad mesh of ``mesh`` along ``field`` (best mirror-averaged), exactly symmetric in ``plane``.

    Inputs and sizes as :func:`core.quadrangulate.quadrangulate` (``target_faces`` counts the whole
    mesh). Outputs: a QuadResult whose report describes the whole mesh, with the half's diagnostics
    and a ``mirror`` entry.
    """
    half = cut_at_plane(mesh, plane)
    result = quadrangulate(half.mesh, restricted(field, half), scale=scale,
                           target_faces=None if target_faces is None else max(1, (target_faces + 1) // 2), time_limit=time_limit)
    t = time.perf_counter()
    vertices, quads, welded = mirror_weld(result.vertices, result.quads, plane)
    report = dict(result.report)
    irregular = irregular_vertices(quads, len(vertices))
    report.update(
        faces=int(len(quads)),
        vertices=int(len(vertices)),
        irregular_vertices={str(k): int(len(ids)) for k, ids in sorted(irregular.items())},
        singularities=_mirrored_singularities(mesh, report["singularities"], plane),
        flipped_triangles=2 * int(report["flipped_triangles"]),
        sizes={**report["sizes"], "target_faces": target_faces, "expected_quads": 2.0 * report["sizes"]["expected_quads"],
               "quads": int(len(quads))},
        checks={**report["checks"], **topology_report(quads, len(vertices))},
        timings={**report["timings"], "mirror": round(time.perf_counter() - t, 4)},
        mirror={"half_faces": int(half.mesh.num_faces), "half_quads": int(len(result.quads)), "welded_vertices": welded},
    )
    return QuadResult(vertices, quads, report)


def _mirrored_singularities(mesh: TriMesh, records: list[dict], plane: MirrorPlane) -> list[dict]:
    """The half's singularity records and their mirror images (those off the plane), each naming the
    vertex of the whole mesh nearest to it."""
    from scipy.spatial import cKDTree

    if not records:
        return []
    tree = cKDTree(mesh.vertices)
    position = np.array([r["position"] for r in records], np.float64)
    tol = 1e-6 * max(mesh.bbox_diagonal(), 1e-300)
    off = np.abs(plane.signed_distance(position)) > tol
    out = []
    for records_here, points in ((records, position), ([r for r, o in zip(records, off) if o], plane.reflect(position[off]))):
        for record, p in zip(records_here, points):
            out.append({**record, "vertex": int(tree.query(p)[1]), "position": p.round(9).tolist()})
    return out
