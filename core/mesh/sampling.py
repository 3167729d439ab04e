"""Area-uniform surface samples of a triangle mesh, normalised for shape comparison."""
from __future__ import annotations

import numpy as np

from core.errors import MeshError


def surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """(count, 6) area-uniform surface samples with their faces' unit normals, centred on the
    surface's centroid and scaled to unit RMS radius, so that neither the tessellation nor the
    mesh's units or position matter.

    Inputs: vertices (n, 3), faces (m, 3). The draw is fixed by ``seed``.
    """
    V = np.asarray(vertices, np.float64)
    T = V[np.asarray(faces, np.int64)]
    cross = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    if not np.isfinite(double_area).all() or double_area.sum() <= 0:
        raise MeshError("degenerate", "The mesh has no surface area to estimate its orientation from.")
    rng = np.random.default_rng(seed)
    face = rng.choice(len(T), size=count, p=double_area / double_area.sum())
    r1, r2 = np.sqrt(rng.uniform(size=count)), rng.uniform(size=count)
    t = T[face]
    p = (1 - r1)[:, None] * t[:, 0] + (r1 * (1 - r2))[:, None] * t[:, 1] + (r1 * r2)[:, None] * t[:, 2]
    centroid = (double_area[:, None] * T.mean(axis=1)).sum(axis=0) / double_area.sum()
    p = p - centroid
    p /= max(np.sqrt((p**2).sum(axis=1).mean()), 1e-300)
    n = cross[face] / np.maximum(double_area[face], 1e-300)[:, None]
    return np.concatenate([p, n], axis=1)
