"""Triangles of a mesh's polygons (OBJ n-gons): a fan where the polygon is convex, ear clipping where not.

A fan from the first corner folds a concave polygon (an L, a star): some of its triangles face
the other way and overlap the others. Each polygon is seen in the plane across its Newell normal
(the normal of its area vector, which points along its winding); convex ones keep the fan,
concave ones are cut ear by ear (a corner that turns with the winding and holds no other corner
is cut off), and a polygon that crosses itself, where no ear is left, keeps the fan for the rest.
"""
from __future__ import annotations

import numpy as np

#: turns and areas below this share of the polygon's squared size count as straight (collinear corners)
STRAIGHT = 1e-12


def polygon_triangles(polygons: list[list[int]], vertices: np.ndarray) -> np.ndarray:
    """(t, 3) triangles of ``polygons`` (lists of at least three vertex ids into (n, 3) ``vertices``), each
    polygon's triangles in its order and winding."""
    by_size: dict[int, list[int]] = {}
    for k, p in enumerate(polygons):
        by_size.setdefault(len(p), []).append(k)
    pieces: dict[int, np.ndarray] = {}
    for n, ks in by_size.items():
        ids = np.asarray([polygons[k] for k in ks], np.int64)
        fans = _fans(ids)
        if n > 3:
            concave = ~_convex(vertices[ids])
            for row in np.nonzero(concave)[0]:
                fans[row] = ids[row][_ear_clipping(vertices[ids[row]])]
        for k, tris in zip(ks, fans):
            pieces[k] = tris
    if not polygons:
        return np.zeros((0, 3), np.int64)
    return np.concatenate([pieces[k] for k in range(len(polygons))]).reshape(-1, 3)


def _fans(ids: np.ndarray) -> np.ndarray:
    """(k, n-2, 3) the fan from the first corner of each of (k, n) polygons."""
    n = ids.shape[1]
    i = np.arange(1, n - 1)
    return np.stack([np.repeat(ids[:, :1], n - 2, axis=1), ids[:, i], ids[:, i + 1]], axis=2)


def _plane_coordinates(points: np.ndarray) -> np.ndarray:
    """(..., n, 2) corners of (..., n, 3) polygons in the plane across their Newell normals, the winding
    counter-clockwise."""
    normal = np.cross(points, np.roll(points, -1, axis=-2)).sum(axis=-2)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-300)
    helper = np.where(np.abs(normal[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.cross(normal, helper)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(normal, x)
    centred = points - points.mean(axis=-2, keepdims=True)
    return np.stack([(centred * x[..., None, :]).sum(-1), (centred * y[..., None, :]).sum(-1)], axis=-1)


def _turns(p: np.ndarray) -> np.ndarray:
    """(..., n) the cross product of the edges into and out of each corner of (..., n, 2) polygons."""
    into, out = p - np.roll(p, 1, axis=-2), np.roll(p, -1, axis=-2) - p
    return into[..., 0] * out[..., 1] - into[..., 1] * out[..., 0]


def _convex(points: np.ndarray) -> np.ndarray:
    """(k,) whether each of (k, n, 3) polygons is convex in its plane: no corner turns against the winding."""
    p = _plane_coordinates(points)
    size = np.square(p).sum(axis=(-2, -1))
    return (_turns(p) >= -STRAIGHT * size[:, None]).all(axis=1)


def _ear_clipping(points: np.ndarray) -> np.ndarray:
    """(n-2, 3) corner indices of a triangulation of one (n, 3) polygon that keeps its winding."""
    p = _plane_coordinates(points)
    tol = STRAIGHT * float(np.square(p).sum())
    left = list(range(len(p)))
    triangles = []
    while len(left) > 3:
        for j in range(len(left)):
            a, b, c = left[j - 1], left[j], left[(j + 1) % len(left)]
            if _turns(p[[a, b, c]])[1] <= tol:
                continue  # a reflex or straight corner is no ear
            others = [o for o in left if o not in (a, b, c)]
            if others and _inside(p[others], p[a], p[b], p[c], tol).any():
                continue
            triangles.append((a, b, c))
            left.pop(j)
            break
        else:  # no ear: the polygon crosses itself; the rest as a fan
            triangles.extend((left[0], left[i], left[i + 1]) for i in range(1, len(left) - 1))
            left = []
            break
    if len(left) == 3:
        triangles.append(tuple(left))
    return np.asarray(triangles, np.int64)


def _inside(q: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float) -> np.ndarray:
    """(m,) whether (m, 2) points lie in the counter-clockwise triangle abc or on its edges."""
    def side(u, v):
        return (v[0] - u[0]) * (q[:, 1] - u[1]) - (v[1] - u[1]) * (q[:, 0] - u[0])
    return (side(a, b) >= -tol) & (side(b, c) >= -tol) & (side(c, a) >= -tol)
