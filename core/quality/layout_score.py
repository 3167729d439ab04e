"""Layout score of a quad mesh against the expert's quad mesh of the same surface.

The quad-mesh scores of DESIGN.md ("How quad-mesh structure is measured"): edge flow to the
expert's §3.1 frame, irregular vertices, singularity recall / precision, density fidelity,
quad count and two-sided Hausdorff distance. What users see is the layout, so this is what
a change to the field or the quadrangulator is judged by.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import igl
import numpy as np
from scipy.spatial import cKDTree

from core.mesh.quadmesh import irregular_vertices, quad_edges, triangulate_quads
from core.quality.edge_flow import edge_flow_angles

#: singularity match radii, in expert median edge lengths
SINGULARITY_RADII = (2.0, 4.0)


@dataclass(frozen=True)
class EdgeFlow:
    """Angle (degrees) of the output edges to the nearer expert frame direction."""

    mean_deg: float
    median_deg: float
    p90_deg: float


@dataclass(frozen=True)
class SingularityMatch:
    """Recall and precision of irregular-vertex positions within ``radius_edges`` expert median
    edge lengths; None where the set it is a share of is empty."""

    radius_edges: float
    recall: float | None
    precision: float | None


@dataclass(frozen=True)
class DensityFidelity:
    """|log2(output edge length / expert edge length)| per output vertex, global median removed."""

    median_abs_log2: float
    p90_abs_log2: float


@dataclass(frozen=True)
class LayoutScore:
    """All layout scores of one output quad mesh against one expert quad mesh."""

    quads: int
    expert_quads: int
    quad_ratio: float
    edge_flow: EdgeFlow
    irregular_by_valence: dict[int, int]
    expert_irregular_by_valence: dict[int, int]
    singularities: list[SingularityMatch]
    density: DensityFidelity
    hausdorff_rel: float

    def to_json(self) -> dict:
        """Plain nested dict (valence keys as strings, as JSON has them)."""
        out = asdict(self)
        for key in ("irregular_by_valence", "expert_irregular_by_valence"):
            out[key] = {str(k): v for k, v in out[key].items()}
        return out


def mean_incident_edge_length(vertices: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Mean length of the edges at each vertex (0 for unused vertices).

    Inputs: vertices (n,3), quads (q,4). Outputs: (n,).
    """
    edges, _ = quad_edges(quads)
    length = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    n = len(vertices)
    total = np.bincount(edges.ravel(), weights=np.repeat(length, 2), minlength=n)
    count = np.bincount(edges.ravel(), minlength=n)
    return total / np.maximum(count, 1)


def median_edge_length(vertices: np.ndarray, quads: np.ndarray) -> float:
    edges, _ = quad_edges(quads)
    return float(np.median(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)))


def _share_matched(points: np.ndarray, targets: np.ndarray, radius: float) -> float | None:
    """Share of ``points`` (k,3) with a row of ``targets`` (m,3) within ``radius``; None if k = 0."""
    if len(points) == 0:
        return None
    if len(targets) == 0:
        return 0.0
    dist, _ = cKDTree(targets).query(points, distance_upper_bound=radius)
    return float(np.mean(np.isfinite(dist)))


def singularity_matches(ours: np.ndarray, expert: np.ndarray, edge_length: float,
                        radii: tuple[float, ...] = SINGULARITY_RADII) -> list[SingularityMatch]:
    """Recall (expert irregular vertices with one of ours nearby) and precision (the converse).

    Inputs: ours (k,3), expert (m,3) irregular-vertex positions; ``edge_length`` the expert's
    median edge length, the unit of ``radii``.
    """
    return [
        SingularityMatch(r, _share_matched(expert, ours, r * edge_length), _share_matched(ours, expert, r * edge_length))
        for r in radii
    ]


def density_fidelity(vertices: np.ndarray, quads: np.ndarray, ref_vertices: np.ndarray, ref_quads: np.ndarray) -> DensityFidelity:
    """Relative sizing against the expert's, up to one global scale (the median is removed)."""
    used = np.unique(quads)
    ref_used = np.unique(ref_quads)
    ours = mean_incident_edge_length(vertices, quads)[used]
    theirs = mean_incident_edge_length(ref_vertices, ref_quads)[ref_used]
    _, nearest = cKDTree(ref_vertices[ref_used]).query(vertices[used])
    log_ratio = np.log2(ours / theirs[nearest])
    dev = np.abs(log_ratio - np.median(log_ratio))
    return DensityFidelity(float(np.median(dev)), float(np.percentile(dev, 90)))


def relative_hausdorff(vertices: np.ndarray, quads: np.ndarray, ref_vertices: np.ndarray, ref_quads: np.ndarray) -> float:
    """Two-sided Hausdorff distance (libigl, vertices to surfaces) over the expert's bounding-box diagonal."""
    d = igl.hausdorff(
        np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(triangulate_quads(quads), np.int64),
        np.ascontiguousarray(ref_vertices, np.float64), np.ascontiguousarray(triangulate_quads(ref_quads), np.int64),
    )
    used = ref_vertices[np.unique(ref_quads)]
    return float(d / np.linalg.norm(used.max(0) - used.min(0)))


def _positions_by_valence(quads: np.ndarray, vertices: np.ndarray) -> tuple[dict[int, int], np.ndarray]:
    """Irregular-vertex counts by valence and their positions (k,3)."""
    irregular = irregular_vertices(quads, len(vertices))
    counts = {k: int(len(ids)) for k, ids in irregular.items()}
    ids = np.concatenate(list(irregular.values())) if irregular else np.zeros(0, np.int64)
    return counts, vertices[ids]


def layout_score(vertices: np.ndarray, quads: np.ndarray, ref_vertices: np.ndarray, ref_quads: np.ndarray) -> LayoutScore:
    """Score the quad mesh (vertices (n,3), quads (q,4)) against the expert's (ref_vertices (m,3),
    ref_quads (p,4)); both in the same units and pose."""
    V, Q = np.asarray(vertices, np.float64), np.asarray(quads, np.int64)
    RV, RQ = np.asarray(ref_vertices, np.float64), np.asarray(ref_quads, np.int64)
    angles = edge_flow_angles(V, Q, RV, RQ)
    counts, ours = _positions_by_valence(Q, V)
    ref_counts, theirs = _positions_by_valence(RQ, RV)
    return LayoutScore(
        quads=len(Q),
        expert_quads=len(RQ),
        quad_ratio=len(Q) / len(RQ),
        edge_flow=EdgeFlow(float(angles.mean()), float(np.median(angles)), float(np.percentile(angles, 90))),
        irregular_by_valence=counts,
        expert_irregular_by_valence=ref_counts,
        singularities=singularity_matches(ours, theirs, median_edge_length(RV, RQ)),
        density=density_fidelity(V, Q, RV, RQ),
        hausdorff_rel=relative_hausdorff(V, Q, RV, RQ),
    )
