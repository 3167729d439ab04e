"""Area-uniform surface samples of a triangle mesh, normalised for shape comparison."""
from __future__ import annotations

import numpy as np

from core.errors import MeshError


def world_surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """(count, 6) area-uniform surface samples in the mesh's own coordinates, with their faces' unit normals.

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
    n = cross[face] / np.maximum(double_area[face], 1e-300)[:, None]
    return np.concatenate([p, n], axis=1)


def surface_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(3,) the area-weighted centroid of the surface."""
    T = np.asarray(vertices, np.float64)[np.asarray(faces, np.int64)]
    double_area = np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    return (double_area[:, None] * T.mean(axis=1)).sum(axis=0) / max(double_area.sum(), 1e-300)


def surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """(count, 6) :func:`world_surface_samples` centred on the surface's centroid and scaled to unit
    RMS radius, so that neither the tessellation nor the mesh's units or position matter.

    Inputs: vertices (n, 3), faces (m, 3). The draw is fixed by ``seed``.
    """
    return normalised_surface_samples(vertices, faces, count, seed)[0]


def normalised_surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int,
                               seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """(:func:`surface_samples`, the centre (3,) and the scale they were normalised by): a point x
    of the mesh is at (x - centre) / scale among the samples."""
    samples = world_surface_samples(vertices, faces, count, seed)
    centre = surface_centroid(vertices, faces)
    p = samples[:, :3] - centre
    scale = max(float(np.sqrt((p**2).sum(axis=1).mean())), 1e-300)
    return np.concatenate([p / scale, samples[:, 3:]], axis=1), centre, scale
