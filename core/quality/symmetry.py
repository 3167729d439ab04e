"""How mirror-symmetric a quad mesh is: the share of vertices whose mirror image is a vertex of the same valence."""
from __future__ import annotations

import numpy as np

from core.mesh.mirror_plane import MirrorPlane
from core.mesh.quadmesh import valences
from core.mesh.trimesh import median_edge_length

#: a vertex has a mirror partner when a vertex lies this close to its mirror image (share of the median edge)
PARTNER_EDGE_SHARE = 0.01


def symmetry_report(vertices: np.ndarray, quads: np.ndarray, plane: MirrorPlane | None, residual: float | None) -> dict:
    """The plane enforced (or None), the input's residual against it, and the quad mesh's mirror partners.

    Inputs: vertices (k,3), quads (q,4), ``plane``, ``residual`` (mean reflection distance of the
    input in RMS radii, from core.mesh.mirror_plane). Outputs (JSON-ready): ``mirrored_vertex_fraction``,
    the share of vertices with a vertex within PARTNER_EDGE_SHARE median edge lengths of their mirror
    image, and ``matching_valence_fraction``, the share whose partner also has their valence (both
    None without a plane).
    """
    report = {"plane": plane.to_json() if plane else None, "residual": residual,
              "mirrored_vertex_fraction": None, "matching_valence_fraction": None}
    if plane is None or len(quads) == 0:
        return report
    from scipy.spatial import cKDTree

    V = np.asarray(vertices, np.float64)
    Q = np.asarray(quads, np.int64)
    edge = median_edge_length(V, Q)
    distance, partner = cKDTree(V).query(plane.reflect(V))
    has_partner = distance <= PARTNER_EDGE_SHARE * edge
    valence = valences(Q, len(V))
    report["mirrored_vertex_fraction"] = float(has_partner.mean())
    report["matching_valence_fraction"] = float((has_partner & (valence[partner] == valence)).mean())
    return report
