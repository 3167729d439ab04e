"""Meshes that are not human bodies, built in code: what the body likeness must tell apart.

Each function returns (vertices (n, 3), triangles (m, 3)); the pieces of an assembly are
separate closed meshes, as a modeller's export would have them.
"""
from __future__ import annotations

import numpy as np
import trimesh


def torus() -> tuple[np.ndarray, np.ndarray]:
    m = trimesh.creation.torus(major_radius=2.0, minor_radius=0.7, major_sections=64, minor_sections=32)
    return np.asarray(m.vertices), np.asarray(m.faces)


def cube() -> tuple[np.ndarray, np.ndarray]:
    m = trimesh.creation.box(extents=(2.0, 2.0, 2.0)).subdivide().subdivide().subdivide()
    return np.asarray(m.vertices), np.asarray(m.faces)


def sphere() -> tuple[np.ndarray, np.ndarray]:
    m = trimesh.creation.icosphere(subdivisions=4)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _assembly(parts: list[trimesh.Trimesh]) -> tuple[np.ndarray, np.ndarray]:
    both = trimesh.util.concatenate(parts)
    return np.asarray(both.vertices), np.asarray(both.faces)


def chair() -> tuple[np.ndarray, np.ndarray]:
    """Seat, back and four legs: six boxes."""
    parts = [((4, 0.4, 4), (0, 3, 0)), ((4, 4, 0.4), (0, 5.25, -1.8))]
    parts += [((0.4, 3, 0.4), (x, 1.5, z)) for x in (-1.8, 1.8) for z in (-1.8, 1.8)]
    boxes = []
    for extents, at in parts:
        box = trimesh.creation.box(extents=extents).subdivide().subdivide()
        box.apply_translation(at)
        boxes.append(box)
    return _assembly(boxes)


def quadruped() -> tuple[np.ndarray, np.ndarray]:
    """A four-legged animal of ellipsoids: body, head, neck and legs."""
    pieces = [((3.0, 1.3, 1.3), (0, 3.2, 0)), ((0.9, 0.8, 0.7), (3.6, 4.4, 0)), ((1.0, 0.45, 0.45), (2.7, 3.9, 0))]
    pieces += [((0.35, 1.3, 0.35), (x, 1.3, z)) for x in (-2.0, 2.0) for z in (-0.8, 0.8)]
    blobs = []
    for radii, at in pieces:
        blob = trimesh.creation.icosphere(subdivisions=3)
        blob.apply_scale(radii)
        blob.apply_translation(at)
        blobs.append(blob)
    return _assembly(blobs)


def double_torus(resolution: int = 80) -> tuple[np.ndarray, np.ndarray]:
    """A genus-2 surface by marching cubes: the zero set of

    f(x, y, z) = (x (x − 1)² (x − 2) + y²)² + z² − 0.03 on [−0.5, 2.5] × [−1, 1] × [−0.5, 0.5]: two holes
    side by side, around x = 0.5 and x = 1.5.
    """
    from skimage.measure import marching_cubes

    axes = [np.linspace(lo, hi, int(resolution * (hi - lo) / 2)) for lo, hi in ((-0.6, 2.6), (-1.2, 1.2), (-0.6, 0.6))]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    f = (x * (x - 1) ** 2 * (x - 2) + y**2) ** 2 + z**2 - 0.03
    spacing = [a[1] - a[0] for a in axes]
    V, F, _, _ = marching_cubes(f, 0.0, spacing=spacing)
    return V + [a[0] for a in axes], F.astype(np.int64)


NON_BODIES = {"torus": torus, "cube": cube, "sphere": sphere, "chair": chair, "quadruped": quadruped,
              "double-torus": double_torus}
