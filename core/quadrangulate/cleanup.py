"""Stage 7: clean-up and checks of the extracted quads.

Unused vertices dropped, quads with a repeated vertex dropped (counted), doublets merged
(core.quadrangulate.doublets), orientation made to
agree with the input surface's normals, vertices projected back onto the input triangles,
detached fragments dropped (core.quadrangulate.fragments), holes the extractor left closed with
quads (core.quadrangulate.holes), and a topology report (manifold, closed, consistently oriented,
Euler characteristic, connected components).
"""
from __future__ import annotations

import igl
import numpy as np

from core.mesh import MeshError
from core.mesh.quadmesh import face_components, topology_report
from core.quadrangulate.doublets import dissolve_doublets
from core.quadrangulate.fragments import drop_fragments
from core.quadrangulate.holes import fill_holes

#: a parametrization is refused when its integer grid holds more than this many times the quads the field asks for
MAX_GRID_GROWTH = 4.0
#: ... or when its triangles' edges together cross more than this many iso-lines per triangle and quad
#: (a healthy map crosses a few; a map collapsed onto a line can be thin yet millions of units long)
MAX_CROSSINGS_PER_ELEMENT = 64.0
#: ... or when folded triangles hold more than this share of its grid area after the flip repair (bodies fold a few
#: hundredths of a percent; a map folded over a tenth of its area does not follow the field), on a mesh of at least
#: 16 triangles (a lone triangle gets its own error: no quads). By area, not by count: a coarse input's triangles
#: can hold a thousand quads each, and a few small folds among them leave the rest of the map sound
MAX_FLIPPED_SHARE = 0.1


def check_parametrization(uv: np.ndarray, expected_quads: float, index4: np.ndarray) -> dict:
    """Refuse an integer-grid map that has blown up or collapsed, before extraction spends minutes on it.

    A grid far larger than the field's sizes (folds piled on folds) means the seamless solve
    failed; the MeshError says so and names the likely cause (cones a quad mesh cannot have,
    index ±1 or more, e.g. the poles of a surface of revolution's principal-direction field).
    A map squeezed onto a line has little area but enormous length, and tracing its iso-lines
    would not end; it is refused by the total length of its triangle edges in grid units. A map
    folded over more than MAX_FLIPPED_SHARE of its area is refused too.
    Returns the measured numbers for the report otherwise.
    """
    from core.quadrangulate.energy import signed_uv_areas

    area = signed_uv_areas(uv)
    flipped = float((area <= 0).mean()) if len(area) else 0.0
    grid_quads = 0.5 * float(np.abs(area).sum())
    crossings = float(np.abs(uv - np.roll(uv, -1, axis=1)).sum())  # iso-lines crossed by all edges (twice)
    big = np.abs(index4) >= 4
    cause = (
        f" The field has {int(big.sum())} singularities of index ±1 or more (valence 0 or ≥ 8), which a quad mesh "
        "cannot have; use a smoother field or another method." if big.any() else ""
    )
    if crossings > MAX_CROSSINGS_PER_ELEMENT * (len(uv) + expected_quads) + 1024:
        raise MeshError(
            "parametrization_failed",
            f"The seamless parametrization collapsed ({100 * flipped:.0f}% of triangles flipped): its triangles are "
            f"about {crossings / 2:.3g} grid units long in all, for {len(uv)} triangles and {expected_quads:.3g} "
            f"expected quads.{cause or ' The field cannot be followed on this mesh; try a smaller scale, a finer mesh or another method.'}",
        )
    if grid_quads > MAX_GRID_GROWTH * expected_quads + 16:
        raise MeshError(
            "parametrization_failed",
            f"The seamless parametrization folded ({100 * flipped:.0f}% of triangles flipped) and its grid holds about "
            f"{grid_quads:.3g} quads where the field asks for {expected_quads:.3g}.{cause or ' Try a smoother field or another method.'}",
        )
    folded_area = float(np.abs(area[area <= 0]).sum()) / max(float(np.abs(area).sum()), 1e-300)
    if folded_area > MAX_FLIPPED_SHARE and len(uv) >= 16:
        advice = cause or " The field cannot be followed on this mesh; try a finer mesh or another method."
        raise MeshError("parametrization_failed", f"The seamless parametrization folded {100 * flipped:.0f}% of its "
                        f"{len(uv)} triangles, {100 * folded_area:.0f}% of its area.{advice}")
    return {"flipped_fraction": flipped, "grid_quads": grid_quads, "grid_crossings": crossings / 2}


def clean(tri_vertices: np.ndarray, tri_faces: np.ndarray, vertices: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    quads = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    report: dict = {}
    srt = np.sort(quads, axis=1)
    degenerate = (srt[:, 1:] == srt[:, :-1]).any(axis=1)
    report["degenerate_quads_dropped"] = int(degenerate.sum())
    quads, report["doublets_dissolved"] = dissolve_doublets(quads[~degenerate], len(vertices))
    if len(quads) == 0:
        return np.zeros((0, 3)), np.zeros((0, 4), dtype=np.int64), {**report, "projected_max_distance": 0.0, "reoriented_quads": 0}
    used, inverse = np.unique(quads, return_inverse=True)
    vertices, quads = vertices[used], inverse.reshape(-1, 4)

    sq, tri, closest = igl.point_mesh_squared_distance(
        np.ascontiguousarray(vertices), np.ascontiguousarray(tri_vertices, dtype=np.float64), np.ascontiguousarray(tri_faces, dtype=np.int64)
    )
    report["projected_max_distance"] = float(np.sqrt(np.max(sq)))
    vertices = np.asarray(closest, dtype=np.float64)
    nearest_triangle = np.asarray(tri, dtype=np.int64)
    vertices, quads, nearest_triangle, report["fragments"] = _without_fragments(tri_vertices, tri_faces, vertices, quads, nearest_triangle)

    # orientation: the extractor keeps the input's orientation; a component whose quads mostly
    # disagree with the input's normals (the input itself was inside out) is flipped as a whole
    wrong = _disagreeing_components(np.asarray(tri_vertices, float), np.asarray(tri_faces, np.int64)[nearest_triangle[quads[:, 0]]], vertices, quads)
    report["reoriented_quads"] = int(wrong.sum())
    quads = quads.copy()
    quads[wrong] = quads[wrong][:, ::-1]
    vertices, quads, report["holes"], topology = _closed_holes(tri_vertices, tri_faces, vertices, quads)
    report.update(topology)
    return vertices, quads, report


def _without_fragments(tri_vertices, tri_faces, vertices, quads, nearest_triangle) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """The quads without detached fragments (core.quadrangulate.fragments), unused vertices dropped."""
    keep, fragments = drop_fragments(np.asarray(tri_faces, np.int64), len(tri_vertices), quads, nearest_triangle)
    if not keep.all():
        used, inverse = np.unique(quads[keep], return_inverse=True)
        vertices, quads, nearest_triangle = vertices[used], inverse.reshape(-1, 4), nearest_triangle[used]
    return vertices, quads, nearest_triangle, fragments.to_dict()


def _closed_holes(tri_vertices, tri_faces, vertices, quads) -> tuple[np.ndarray, np.ndarray, dict, dict]:
    """Holes filled where that keeps the mesh manifold and consistently oriented; else unchanged.
    Returns the quad mesh, the holes' report and the mesh's :func:`topology_report`."""
    before = topology_report(quads, len(vertices))
    if before["closed"]:
        return vertices, quads, {"holes_found": 0, "holes_filled": 0, "hole_sizes": [], "odd_holes_paired": 0, "holes_left": []}, before
    if not (before["manifold_edges"] and before["consistently_oriented"]):
        return vertices, quads, {"holes_found": None, "holes_filled": 0, "skipped": "the extracted quads are not manifold and consistently oriented"}, before
    filled_v, filled_q, holes = fill_holes(tri_vertices, tri_faces, vertices, quads)
    after = topology_report(filled_q, len(filled_v))
    if not (after["manifold_edges"] and after["consistently_oriented"]):
        return vertices, quads, {**holes, "holes_filled": 0, "hole_sizes": [], "skipped": "filling would break manifoldness or orientation"}, before
    return filled_v, filled_q, holes, after


def _disagreeing_components(tv: np.ndarray, t: np.ndarray, vertices: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Quads in connected components whose normals mostly point against the input's.

    ``t`` (q,3) is, per quad, the input triangle nearest to its first vertex.
    """
    tri_n = np.cross(tv[t[:, 1]] - tv[t[:, 0]], tv[t[:, 2]] - tv[t[:, 0]])
    tri_n /= np.maximum(np.linalg.norm(tri_n, axis=1, keepdims=True), 1e-300)
    q = vertices[quads]
    agreement = (np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]) * tri_n).sum(axis=1)
    _, comp = face_components(quads, len(vertices))
    return np.bincount(comp, weights=agreement)[comp] < 0
