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
from numba import njit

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
    inner = topo.interior
    pairs = topo.edge_faces[inner]
    ends = topo.edges[inner]
    axis = vertices[ends[:, 1]] - vertices[ends[:, 0]]
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-300)
    normal = face_frames(vertices, np.asarray(faces, np.int64)).n
    # each edge once per direction: the frame of face g carried to face f
    f = np.concatenate([pairs[:, 0], pairs[:, 1]])
    g = np.concatenate([pairs[:, 1], pairs[:, 0]])
    k = np.concatenate([axis, axis])
    cos = np.clip((normal[g] * normal[f]).sum(axis=1), -1.0, 1.0)
    sin = (np.cross(normal[g], normal[f]) * k).sum(axis=1)
    count = np.maximum(np.bincount(f, minlength=len(faces)), 1)[:, None]

    u, v = _passes(f, g, k, cos, sin, count.astype(np.float64), u, v, int(passes), float(weight))
    return u, v


@njit(cache=True)
def _line_angle_deg(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """core.fields.frame_field.line_angle_deg of one pair of 3-vectors."""
    na = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    nb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    c = abs(a0 * b0 + a1 * b1 + a2 * b2) / max(na * nb, 1e-300)
    return np.degrees(np.arccos(min(max(c, 0.0), 1.0)))


@njit(cache=True)
def _passes(f, g, k, cos, sin, count, u, v, passes, weight):
    """The smoothing passes over the (f <- g) pairs: frame g carried about k onto face f (Rodrigues), matched in
    both orderings (each by its trust) and added to f's step; then every face moves ``weight`` of its mean step.
    A face's steps are added in a fixed order (all pairs in one ordering, then in the other), so the result is
    deterministic."""
    n = u.shape[0]
    carried = np.empty((f.shape[0], 2, 3))
    for _ in range(passes):
        for e in range(f.shape[0]):
            c, s, ge = cos[e], sin[e], g[e]
            k0, k1, k2 = k[e, 0], k[e, 1], k[e, 2]
            for w in range(2):
                x0, x1, x2 = (u[ge, 0], u[ge, 1], u[ge, 2]) if w == 0 else (v[ge, 0], v[ge, 1], v[ge, 2])
                kx = k0 * x0 + k1 * x1 + k2 * x2
                carried[e, w, 0] = x0 * c + (k1 * x2 - k2 * x1) * s + k0 * kx * (1.0 - c)
                carried[e, w, 1] = x1 * c + (k2 * x0 - k0 * x2) * s + k1 * kx * (1.0 - c)
                carried[e, w, 2] = x2 * c + (k0 * x1 - k1 * x0) * s + k2 * kx * (1.0 - c)
        step_u = np.zeros((n, 3))
        step_v = np.zeros((n, 3))
        for swap in range(2):  # both orderings, each by how well it matches (a tie blends them)
            for e in range(f.shape[0]):
                fe = f[e]
                a0, a1, a2 = carried[e, swap, 0], carried[e, swap, 1], carried[e, swap, 2]
                b0, b1, b2 = carried[e, 1 - swap, 0], carried[e, 1 - swap, 1], carried[e, 1 - swap, 2]
                u0, u1, u2, v0, v1, v2 = u[fe, 0], u[fe, 1], u[fe, 2], v[fe, 0], v[fe, 1], v[fe, 2]
                if a0 * u0 + a1 * u1 + a2 * u2 < 0:
                    a0, a1, a2 = -a0, -a1, -a2
                if b0 * v0 + b1 * v1 + b2 * v2 < 0:
                    b0, b1, b2 = -b0, -b1, -b2
                angles = _line_angle_deg(u0, u1, u2, a0, a1, a2) + _line_angle_deg(v0, v1, v2, b0, b1, b2)
                trust = min(max(1.0 - angles / 90.0, 0.0), 1.0)
                step_u[fe, 0] += trust * (a0 - u0)
                step_u[fe, 1] += trust * (a1 - u1)
                step_u[fe, 2] += trust * (a2 - u2)
                step_v[fe, 0] += trust * (b0 - v0)
                step_v[fe, 1] += trust * (b1 - v1)
                step_v[fe, 2] += trust * (b2 - v2)
        u = u + weight * step_u / count
        v = v + weight * step_v / count
    return u, v
