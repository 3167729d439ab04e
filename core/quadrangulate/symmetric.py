"""An exactly mirror-symmetric quad mesh: quadrangulate one half, then mirror it and weld along the plane.

The mesh is cut at the plane (:func:`core.mesh.halve.cut_at_plane`), so the half's new boundary lies
on the plane. The quadrangulator puts every boundary on an integer iso-line and snaps the frames of
boundary faces to it, so the half's quads meet the plane in a row of edges. Those edges' vertices are
put exactly on the plane and shared by the mirror image (each quad reflected, its corners reversed to
keep the orientation), so every vertex has its mirror image among the vertices and every quad its
mirror quad; a vertex on the plane is its own image, with twice its valence in the half.

Near the plane the half's frames are turned onto the plane's trace over a band of one to two quad edges
(:func:`aligned_near_plane`), so that no cone sits a fraction of an edge from the plane. Where the
half's quads still stop short of the plane (a triangle folded by the map next to a cone leaves a gap),
the half is quadrangulated again at a slightly other size; if every try leaves a gap, the hole it makes
between the halves is filled with quads, and those few quads are the only ones without a mirror image.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from core.errors import MeshError
from core.fields.frame_field import FrameField
from core.fields.frame_matrices import frame_matrices
from core.fields.mirror import restricted
from core.mesh.halve import HalfMesh, cut_at_plane
from core.mesh.mirror_plane import MirrorPlane
from core.mesh.quadmesh import boundary_vertices, irregular_vertices, topology_report
from core.mesh.trimesh import TriMesh, median_edge_length
from core.quadrangulate import QuadResult, quadrangulate
from core.quadrangulate.doublets import without_doublets
from core.quadrangulate.jacobian import global_scale, line_offsets

#: boundary vertices of the half this close to the plane (share of the median quad edge) are welded
WELD_EDGE_SHARE = 0.25
#: size factors of the half's quadrangulation, tried in turn while its quads stop short of the plane
#: somewhere (a triangle folded by the map next to the cut leaves a notch; a slightly other size does not)
RETRY_SIZE_FACTORS = (1.0, 1.02, 0.98)
#: the half's frames are turned onto the plane's trace (the nearer of u, v along it) fully within ALIGN_INNER
#: quad edges of the plane, and by a share falling to nothing at ALIGN_OUTER edges: the snap of the
#: boundary faces alone leaves cones a fraction of an edge from the plane, which no quad layout with the
#: plane on an iso-line can place; in the band they are pushed at least an edge away
ALIGN_INNER, ALIGN_OUTER = 1.0, 2.0
#: the field's cones within this many local quad edges of the plane (and at most that many triangle edges)
#: are moved onto it before the cut (:func:`cones_at_plane`)
CONE_SNAP_EDGES, CONE_SNAP_TRIANGLE_EDGES = 0.75, 1.0
#: cuts of :func:`half_for_layout` (each moving the half's cones too near the plane onto it)
CUT_ROUNDS = 3
#: the half's boundary off the plane must be the input's own, within this many quad edges (where an input
#: boundary meets the plane, the half has a corner that its quads may round off)
INPUT_BOUNDARY_EDGES = 3.0


@dataclass
class Weld:
    """The welded whole: vertices (k',3), quads (2q,4), how many vertices the halves share, its topology_report."""

    vertices: np.ndarray
    quads: np.ndarray
    welded_vertices: int
    topology: dict


def mirror_weld(vertices: np.ndarray, quads: np.ndarray, plane: MirrorPlane) -> Weld:
    """The half quad mesh and its mirror image, sharing the half's boundary vertices on the plane.

    Inputs: vertices (k,3), quads (q,4) of the half. Output: the :class:`Weld`. MeshError('symmetry_failed')
    when the halves do not join into a manifold, consistently oriented mesh along the plane.
    """
    V = np.array(vertices, np.float64)
    Q = np.asarray(quads, np.int64)
    d = plane.signed_distance(V)
    on_plane = boundary_vertices(Q, len(V)) & _near_plane(V, plane, median_edge_length(V, Q))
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
    return Weld(vertices_out, quads_out, int(on_plane.sum()), whole)


def stops_short(vertices: np.ndarray, quads: np.ndarray, plane: MirrorPlane, input_boundary: np.ndarray) -> bool:
    """Whether the half's quads leave a gap to the plane somewhere: a boundary vertex that is neither on the
    plane nor within INPUT_BOUNDARY_EDGES quad edges of the input's own boundary points (b,3)."""
    V, Q = np.asarray(vertices, np.float64), np.asarray(quads, np.int64)
    edge = median_edge_length(V, Q)
    loose = boundary_vertices(Q, len(V)) & ~_near_plane(V, plane, edge)
    if not loose.any():
        return False
    if len(input_boundary) == 0:
        return True
    from scipy.spatial import cKDTree

    return bool((cKDTree(input_boundary).query(V[loose])[0] > INPUT_BOUNDARY_EDGES * edge).any())


def _near_plane(V: np.ndarray, plane: MirrorPlane, edge: float) -> np.ndarray:
    """(k,) the vertices within WELD_EDGE_SHARE quad edges (of length ``edge``) of the plane; the boundary
    vertices among them are the ones the weld shares between the halves."""
    return np.abs(plane.signed_distance(V)) <= WELD_EDGE_SHARE * edge


def quadrangulate_symmetric(
    mesh: TriMesh,
    field: FrameField,
    plane: MirrorPlane,
    *,
    scale: float | None = None,
    target_faces: int | None = None,
    time_limit: float | None = None,
) -> QuadResult:
    """The quad mesh of ``mesh`` along ``field`` (mirror-averaged, for the best layout), exactly symmetric in ``plane``.

    Inputs and sizes as :func:`core.quadrangulate.quadrangulate` (``target_faces`` counts the whole
    mesh). Outputs: a QuadResult whose report describes the whole mesh, with the half's diagnostics
    and a ``mirror`` entry.
    """
    half, half_field = half_for_layout(mesh, field, plane, scale, target_faces)
    input_boundary = _boundary_points(mesh)
    for attempts, factor in enumerate(RETRY_SIZE_FACTORS, start=1):  # noqa: B007 (the count is reported)
        result = quadrangulate(half.mesh, half_field, **_sizes(scale, target_faces, factor), time_limit=time_limit)
        gap = stops_short(result.vertices, result.quads, plane, input_boundary)
        if not gap:
            break
    t = time.perf_counter()
    weld = mirror_weld(result.vertices, result.quads, plane)
    vertices, quads, topology, holes = weld.vertices, weld.quads, weld.topology, None
    if gap:
        vertices, quads, holes, topology = _with_gaps_filled(mesh, vertices, quads)
    vertices, quads, welded_doublets = without_doublets(vertices, quads)  # a valence-1 corner of the half on the plane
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
        checks={**report["checks"], **topology},
        timings={**report["timings"], "mirror": round(time.perf_counter() - t, 4)},
        mirror={"half_faces": int(half.mesh.num_faces), "half_quads": int(len(result.quads)), "welded_vertices": weld.welded_vertices,
                "attempts": attempts, "gaps_filled": 0 if holes is None else holes["holes_filled"],
                "doublets_dissolved": welded_doublets},
    )
    return QuadResult(vertices, quads, report)


def cones_at_plane(mesh: TriMesh, field: FrameField, plane: MirrorPlane, vertices: np.ndarray, scale: float | None,
                   target_faces: int | None) -> np.ndarray:
    """The cone ``vertices`` (ids into ``mesh``) too near the plane for a layout with the plane on an iso-line:
    within CONE_SNAP_EDGES local quad edges of it, and at most CONE_SNAP_TRIANGLE_EDGES triangle edges away.

    Cut onto the plane, such a cone becomes a corner of the half's boundary, and with its mirror image an
    irregular vertex of even valence on the plane (two valence-5 cones a valence-6 vertex); left where it
    is, it lies a fraction of an edge from an iso-line and folds the map around it.
    """
    vertices = np.asarray(vertices, np.int64)
    if len(vertices) == 0:
        return vertices
    face_edge = _quad_edges(mesh, frame_matrices(field.local_u, field.local_v)[0], scale, target_faces)
    vertex_edge = np.zeros(len(mesh.vertices))  # the largest of its faces' (a cone's own frames shrink)
    np.maximum.at(vertex_edge, mesh.faces.ravel(), np.repeat(face_edge, 3))
    distance = np.abs(plane.signed_distance(mesh.vertices[vertices]))
    limit = np.minimum(CONE_SNAP_EDGES * vertex_edge[vertices], CONE_SNAP_TRIANGLE_EDGES * median_edge_length(mesh.vertices, mesh.faces))
    return vertices[distance <= limit]


def half_for_layout(mesh: TriMesh, field: FrameField, plane: MirrorPlane, scale: float | None,
                    target_faces: int | None) -> tuple[HalfMesh, FrameField]:
    """The half to quadrangulate and its field: cut with the cones too near the plane moved onto it.

    The whole field's cones are checked first; the half's own field (cut, aligned near the plane) can
    have further cones there where the cut bends sharply (the crotch), so it is cut again with those
    moved too, up to CUT_ROUNDS times.
    """
    from core.fields.singularities import field_singularities

    half_target = _half_target(target_faces)
    snap = cones_at_plane(mesh, field, plane, [r["vertex"] for r in field.singularities], scale, target_faces)
    for _ in range(CUT_ROUNDS):
        half = cut_at_plane(mesh, plane, also_snap=snap)
        half_field = aligned_near_plane(half.mesh, restricted(field, half), plane, scale, half_target)
        interior = [r["vertex"] for r in field_singularities(half.mesh, half_field) if not half.mesh.boundary_vertices[r["vertex"]]]
        near = half.source_vertex[cones_at_plane(half.mesh, half_field, plane, interior, scale, half_target)]
        new = np.setdiff1d(near[near >= 0], snap)
        if len(new) == 0:
            break
        snap = np.union1d(snap, new)
    return half, half_field


def aligned_near_plane(mesh: TriMesh, field: FrameField, plane: MirrorPlane, scale: float | None,
                       target_faces: int | None) -> FrameField:
    """``field`` with the frames near ``plane`` turned onto the plane's trace in their faces.

    Inputs: the half ``mesh`` (m faces), its ``field``, the plane, and the half's sizes. Outputs: a FrameField on the same faces. Each face's turn is
    the angle from the plane's trace to the nearer of its u, v (as lines), times a weight that is 1 within
    ALIGN_INNER local quad edges of the plane and falls linearly to 0 at ALIGN_OUTER.
    """
    frames = mesh.frames
    A, _ = frame_matrices(field.local_u, field.local_v)
    edge = _quad_edges(mesh, A, scale, target_faces)
    reach = np.abs(plane.signed_distance(frames.p)) / np.maximum(edge, 1e-300)
    weight = np.clip((ALIGN_OUTER - reach) / (ALIGN_OUTER - ALIGN_INNER), 0.0, 1.0)
    trace = np.cross(frames.n, plane.normal)  # the plane's intersection line with each face's plane
    band = np.nonzero((weight > 0) & (np.linalg.norm(trace, axis=1) > 0.1))[0]
    angle = -weight[band] * line_offsets(A, band, frames.take(band).to_local(trace[band]))
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    turn = lambda a: np.concatenate([c * a[:, :1] - s * a[:, 1:], s * a[:, :1] + c * a[:, 1:]], axis=1)  # noqa: E731
    local_u, local_v = field.local_u.copy(), field.local_v.copy()
    local_u[band], local_v[band] = turn(local_u[band]), turn(local_v[band])
    return FrameField(frames, local_u, local_v, provenance=dict(field.provenance))


def _half_target(target_faces: int | None) -> int | None:
    """The half's share of a target quad count (None stays None)."""
    return None if target_faces is None else max(1, (target_faces + 1) // 2)


def _quad_edges(mesh: TriMesh, A: np.ndarray, scale: float | None, target_faces: int | None) -> np.ndarray:
    """(m,) each face's quad edge length: sqrt |det A_f| times the global scale the sizes give ``mesh``."""
    return np.sqrt(np.abs(np.linalg.det(A))) * global_scale(A, mesh.frames.area, target_faces, scale)


def _with_gaps_filled(mesh: TriMesh, vertices: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict, dict]:
    """The welded mesh with the holes its gaps at the plane left filled by quads (core.quadrangulate.holes),
    with the fill's report and its topology_report; the filled quads are the only ones without a mirror image.
    MeshError('symmetry_failed') when a hole stays."""
    from core.quadrangulate.holes import fill_holes

    filled_v, filled_q, holes = fill_holes(mesh.vertices, mesh.faces, vertices, quads)
    topo = topology_report(filled_q, len(filled_v))
    if holes["holes_left"] or not (topo["manifold_edges"] and topo["consistently_oriented"]):
        raise MeshError("symmetry_failed", "The half's quads stop short of the mirror plane, and the hole that leaves "
                                           "between the two halves could not be closed.")
    return filled_v, filled_q, holes, topo


def _sizes(scale: float | None, target_faces: int | None, factor: float) -> dict:
    """The half's size arguments: half the target count, or the scale, each times ``factor``."""
    if target_faces is not None:
        return {"scale": None, "target_faces": max(1, round(0.5 * target_faces * factor))}
    if scale is None and factor == 1.0:
        return {"scale": None, "target_faces": None}
    return {"scale": (1.0 if scale is None else scale) * factor, "target_faces": None}


def _boundary_points(mesh: TriMesh, per_edge: int = 8) -> np.ndarray:
    """(b,3) points along the input's boundary edges (none for a closed mesh)."""
    edges = mesh.topology.edges[mesh.topology.boundary_edges]
    t = np.linspace(0.0, 1.0, per_edge)[None, :, None]
    a, b = mesh.vertices[edges[:, 0]][:, None], mesh.vertices[edges[:, 1]][:, None]
    return (a + t * (b - a)).reshape(-1, 3)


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
