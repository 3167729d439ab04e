"""Quality report of a quad mesh against the triangle mesh it was made from.

The numbers users of quad remeshers ask for: element counts, irregular vertices by
valence, geometric fidelity (Hausdorff distance relative to the input's bounding-box
diagonal) and element quality (corner-angle deviation from 90°, aspect ratio), each
with summary statistics and a histogram.
"""
from __future__ import annotations

import numpy as np

from core.mesh.quadmesh import irregular_vertices, topology_report, triangulate_quads

#: histogram bin edges; values beyond the last edge are counted in the last bin
ANGLE_DEVIATION_BINS_DEG = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 90.0, 180.0)
ASPECT_RATIO_BINS = (1.0, 1.1, 1.25, 1.5, 2.0, 3.0, 5.0, 10.0)
DEFAULT_SAMPLES = 20000


def corner_angles_deg(vertices: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """(q,4) interior angle at each quad corner, in degrees."""
    p = vertices[quads]
    prev = np.roll(p, 1, axis=1) - p
    nxt = np.roll(p, -1, axis=1) - p
    cos = (prev * nxt).sum(-1) / np.maximum(np.linalg.norm(prev, axis=-1) * np.linalg.norm(nxt, axis=-1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def aspect_ratios(vertices: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Per quad: the longer of its two mean side lengths over the shorter (1 = square-like).

    The sides are paired as opposite edges (0-1 with 2-3, 1-2 with 3-0), so a long
    thin rectangle scores its length/width ratio.
    """
    p = vertices[quads]
    lengths = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=-1)
    a = 0.5 * (lengths[:, 0] + lengths[:, 2])
    b = 0.5 * (lengths[:, 1] + lengths[:, 3])
    return np.maximum(a, b) / np.maximum(np.minimum(a, b), 1e-300)


def histogram(values: np.ndarray, edges: tuple[float, ...]) -> dict:
    """Counts per bin [edges[i], edges[i+1]); values past the last edge go in the last bin."""
    clipped = np.clip(np.asarray(values, float), edges[0], np.nextafter(edges[-1], -np.inf))
    counts, _ = np.histogram(clipped, bins=np.asarray(edges, float))
    return {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}


def summary(values: np.ndarray) -> dict:
    values = np.asarray(values, float)
    if values.size == 0:
        return {"mean": None, "std": None, "median": None, "p90": None, "max": None}
    return {
        "mean": float(values.mean()),
        "std": float(values.std()),
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "max": float(values.max()),
    }


def sample_surface(vertices: np.ndarray, triangles: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """``count`` area-weighted random points on triangles, plus the vertices they use (so corners are covered).

    Of the vertices, at most ``count`` are taken (a seeded random subset beyond that), so the work
    stays on a budget however fine the mesh: a quad mesh has more vertices than samples, and all of
    them lie on the input already (the clean-up projects them there).
    """
    rng = np.random.default_rng(seed)
    v0, v1, v2 = (vertices[triangles[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
    total = float(area.sum())
    if total <= 0 or count <= 0:
        return np.asarray(vertices, float)
    tri = rng.choice(len(triangles), size=count, p=area / total)
    r1, r2 = rng.random(count), rng.random(count)
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    points = v0[tri] + r1[:, None] * (v1[tri] - v0[tri]) + r2[:, None] * (v2[tri] - v0[tri])
    used = np.flatnonzero(np.bincount(triangles.ravel(), minlength=len(vertices)))  # np.unique's, in linear time
    if len(used) > count:
        used = rng.choice(used, size=count, replace=False)
    return np.concatenate([points, np.unique(vertices[used], axis=0)])


def hausdorff(
    tri_vertices: np.ndarray, tri_faces: np.ndarray, quad_vertices: np.ndarray, quads: np.ndarray, samples: int = DEFAULT_SAMPLES
) -> dict:
    """Sampled one- and two-sided Hausdorff distances, relative to the input's bbox diagonal.

    Each side is ``samples`` area-weighted points plus up to ``samples`` of its vertices
    (:func:`sample_surface`).

    ``quad_to_input`` is the largest distance of a point on the quads to the input
    surface; ``input_to_quad`` the other way round (with the quads split into two
    triangles each); ``two_sided`` the larger of both. Mean distances come along.
    """
    import igl

    diag = max(float(np.linalg.norm(tri_vertices.max(0) - tri_vertices.min(0))), 1e-300)
    quad_tris = triangulate_quads(quads)
    qv = np.ascontiguousarray(quad_vertices, dtype=np.float64)
    tv = np.ascontiguousarray(tri_vertices, dtype=np.float64)
    on_quads = sample_surface(qv, quad_tris, samples, seed=1)
    on_input = sample_surface(tv, tri_faces, samples, seed=2)
    d_qi = np.sqrt(igl.point_mesh_squared_distance(on_quads, tv, np.ascontiguousarray(tri_faces, dtype=np.int64))[0])
    d_iq = np.sqrt(igl.point_mesh_squared_distance(on_input, qv, np.ascontiguousarray(quad_tris, dtype=np.int64))[0])
    return {
        "quad_to_input": float(d_qi.max()) / diag,
        "input_to_quad": float(d_iq.max()) / diag,
        "two_sided": float(max(d_qi.max(), d_iq.max())) / diag,
        "mean_quad_to_input": float(d_qi.mean()) / diag,
        "mean_input_to_quad": float(d_iq.mean()) / diag,
        "bbox_diagonal": diag,
        "samples_per_side": int(samples),
    }


def quality_report(
    tri_vertices: np.ndarray,
    tri_faces: np.ndarray,
    quad_vertices: np.ndarray,
    quads: np.ndarray,
    samples: int = DEFAULT_SAMPLES,
) -> dict:
    """Full report (JSON-ready) of a quad mesh made from the triangle mesh (tri_vertices, tri_faces).

    Irregular vertices follow :func:`core.mesh.quadmesh.irregular_vertices` (interior valence != 4,
    boundary valence not 2 or 3); ``topology`` says whether the result is closed and manifold.
    """
    quad_vertices = np.asarray(quad_vertices, float).reshape(-1, 3)
    quads = np.asarray(quads, np.int64).reshape(-1, 4)
    report: dict = {"faces": int(len(quads)), "vertices": int(len(quad_vertices))}
    if len(quads) == 0:
        report.update(irregular_vertices={"total": 0, "by_valence": {}}, hausdorff=None, corner_angle_deviation_deg=None, aspect_ratio=None)
        return report
    irregular = irregular_vertices(quads, len(quad_vertices))
    by_valence = {str(k): int(len(ids)) for k, ids in sorted(irregular.items())}
    report["irregular_vertices"] = {"total": int(sum(by_valence.values())), "by_valence": by_valence}
    report["topology"] = topology_report(quads, len(quad_vertices))
    report["hausdorff"] = hausdorff(np.asarray(tri_vertices, float), np.asarray(tri_faces, np.int64), quad_vertices, quads, samples)
    deviation = np.abs(corner_angles_deg(quad_vertices, quads) - 90.0).ravel()
    report["corner_angle_deviation_deg"] = {**summary(deviation), "histogram": histogram(deviation, ANGLE_DEVIATION_BINS_DEG)}
    ratio = aspect_ratios(quad_vertices, quads)
    report["aspect_ratio"] = {**summary(ratio), "histogram": histogram(ratio, ASPECT_RATIO_BINS)}
    return report
