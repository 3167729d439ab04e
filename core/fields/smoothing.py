"""Light smoothing of a per-face frame field (the learned field's last step).

The network predicts every face on its own, so neighbouring frames differ by noise that the
expert meshes' fields do not have. A few passes of neighbour averaging remove it: each face's
(u, v) moves part of the way to the mean of its edge neighbours' frames. A neighbour's frame is
first turned into the face's plane about their shared edge (discrete parallel transport) and
matched to the face's frame under the frame's symmetries (either vector negated; u and v in
either order), so averaging never cancels opposite vectors. Each ordering counts in proportion
to how well it matches: fully when the frames agree, not at all when u and v are 45° off on
average. The wrong ordering of a proper frame so gets no weight, a frame whose u and v nearly
share a line blends both, a neighbour across a singularity or with a wild prediction adds little,
and nothing depends on a choice that rounding noise could flip: the result is continuous.
"""
from __future__ import annotations

import numpy as np

from core.fields.frame_field import line_angle_deg
from core.mesh import edge_topology, face_frames


def smooth_frames(
    vertices: np.ndarray, faces: np.ndarray, u: np.ndarray, v: np.ndarray, passes: int, weight: float
) -> tuple[np.ndarray, np.ndarray]:
    """World (u, v) per face after ``passes`` rounds, each pulling a frame ``weight`` of the way towards its
    matched neighbours (each neighbour weighted by its match, so a fully matching ring gives their mean)."""
    u, v = np.array(u, np.float64), np.array(v, np.float64)
    if passes <= 0 or len(faces) < 2:
        return u, v
    vertices = np.asarray(vertices, np.float64)
    topo = edge_topology(np.asarray(faces, np.int64))
    inner = (topo.edge_faces >= 0).all(axis=1)
    pairs = topo.edge_faces[inner]
    ends = topo.edges[inner]
    axis = vertices[ends[:, 1]] - vertices[ends[:, 0]]
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-300)
    normal = face_frames(vertices, np.asarray(faces, np.int64)).n
    # each edge once per direction: the frame of face g carried to face f
    f = np.concatenate([pairs[:, 0], pairs[:, 1]])
    g = np.concatenate([pairs[:, 1], pairs[:, 0]])
    k = np.concatenate([axis, axis])
    cos = np.clip((normal[g] * normal[f]).sum(axis=1), -1.0, 1.0)[:, None]
    sin = (np.cross(normal[g], normal[f]) * k).sum(axis=1)[:, None]
    count = np.maximum(np.bincount(f, minlength=len(faces)), 1)[:, None]

    def carried(x: np.ndarray) -> np.ndarray:  # Rodrigues: rotate x[g] about k taking normal[g] to normal[f]
        y = x[g]
        return y * cos + np.cross(k, y) * sin + k * (k * y).sum(axis=1, keepdims=True) * (1.0 - cos)

    ff = np.concatenate([f, f])
    for _ in range(passes):
        ug, vg, uf, vf = carried(u), carried(v), u[f], v[f]
        steps_u, steps_v = [], []
        for a, b in ((ug, vg), (vg, ug)):  # both orderings, each by how well it matches (a tie blends them)
            a = a * np.where((a * uf).sum(axis=1) < 0, -1.0, 1.0)[:, None]
            b = b * np.where((b * vf).sum(axis=1) < 0, -1.0, 1.0)[:, None]
            trust = np.clip(1.0 - (line_angle_deg(uf, a) + line_angle_deg(vf, b)) / 90.0, 0.0, 1.0)[:, None]
            steps_u.append(trust * (a - uf))
            steps_v.append(trust * (b - vf))
        u = u + weight * _sums(ff, np.concatenate(steps_u), len(u)) / count
        v = v + weight * _sums(ff, np.concatenate(steps_v), len(v)) / count
    return u, v


def _sums(index: np.ndarray, rows: np.ndarray, size: int) -> np.ndarray:
    """(size, d) sums of ``rows`` by ``index``, added in row order (as ``np.add.at`` adds them, several times faster)."""
    return np.stack([np.bincount(index, weights=rows[:, c], minlength=size) for c in range(rows.shape[1])], axis=1)

