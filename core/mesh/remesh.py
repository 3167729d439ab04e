"""Resampling a triangle mesh to a target face count (isotropic remeshing, decimation).

Uses gpytoolbox's Botsch–Kobbelt remesher (MIT) and, for large reductions, pyfqmr's
quadric decimation (MIT) first, which is much faster than remeshing straight down.
"""
from __future__ import annotations

import numpy as np

from core.errors import MeshError
from core.mesh.trimesh import edge_face_counts, face_frames

#: edges longer than this many target edge lengths are bisected before remeshing
LONG_EDGE = 8.0
#: ... unless the bisection would make more faces than this (a needle, a mesh stretched far along one axis):
#: then the mesh is refused rather than remeshed for minutes in gigabytes
MAX_SPLIT_FACES = 2_000_000


def _longest_edge(vertices: np.ndarray, faces: np.ndarray) -> float:
    return float(np.linalg.norm(vertices[faces] - vertices[np.roll(faces, -1, axis=1)], axis=2).max())


def split_face_count(vertices: np.ndarray, faces: np.ndarray, max_edge: float) -> float:
    """Faces after splitting every face into four until its edges are at most ``max_edge`` (each split halves them)."""
    longest = np.linalg.norm(vertices[faces] - vertices[np.roll(faces, -1, axis=1)], axis=2).max(axis=1)
    splits = np.ceil(np.log2(np.maximum(longest / max_edge, 1.0)))
    return float(np.sum(4.0 ** np.minimum(splits, 30)))


def edge_length_for_faces(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> float:
    """Edge length of equilateral triangles that tile the surface in ``target_faces`` faces."""
    area = float(face_frames(vertices, faces).area.sum())
    return float(np.sqrt(area / target_faces * 4.0 / np.sqrt(3.0)))


def decimate(
    vertices: np.ndarray, faces: np.ndarray, target_faces: int, aggressiveness: int = 7
) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge-collapse decimation to about ``target_faces`` faces (pyfqmr's schedule
    ``aggressiveness``: lower is gentler and slower)."""
    import pyfqmr

    simplifier = pyfqmr.Simplify()
    simplifier.setMesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int32))
    simplifier.simplify_mesh(
        target_count=int(target_faces), aggressiveness=aggressiveness, preserve_border=True, verbose=False
    )
    v, f, _ = simplifier.getMesh()
    return np.asarray(v, np.float64), np.asarray(f, np.int64)


def is_edge_manifold(faces: np.ndarray) -> bool:
    """No edge in more than two faces, and no face with a repeated vertex."""
    faces = np.asarray(faces, np.int64)
    if len(faces) == 0 or (faces[:, 0] == faces[:, 1]).any() or (faces[:, 1] == faces[:, 2]).any() or (faces[:, 0] == faces[:, 2]).any():
        return False
    return bool((edge_face_counts(faces) <= 2).all())


def isotropic_remesh(
    vertices: np.ndarray, faces: np.ndarray, target_faces: int, iterations: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Remesh to roughly ``target_faces`` near-equilateral triangles, boundaries kept.

    A much finer input is decimated first (far faster than remeshing straight down). Quadric
    decimation can fold thin parts onto each other (fingers of a posed body) and leave edges in
    three faces, which the remesher refuses; then, or if the remesher fails on the decimated mesh,
    the input itself is remeshed, which is slower but only needs the input to be manifold.
    """
    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if len(f) > 3 * target_faces:
        dv, df = decimate(v, f, 2 * target_faces)
        if is_edge_manifold(df):
            try:
                return _remesh(dv, df, target_faces, iterations)
            except Exception:  # the remesher's C++ errors come in many types; the direct path follows
                pass
    return _remesh(v, f, target_faces, iterations, split_long_edges=True)


def _remesh(v: np.ndarray, f: np.ndarray, target_faces: int, iterations: int, split_long_edges: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """gpytoolbox's remesher at the edge length of ``target_faces`` faces.

    A coarse input with edges over ``LONG_EDGE`` target lengths (a low-poly box, a two-triangle
    plane, long thin triangles) has its long edges bisected first: the remesher only moves
    interior vertices and flips or collapses local edges, so on a mesh whose vertices all lie on
    its boundary it would do nothing.
    """
    import gpytoolbox
    import trimesh

    h = edge_length_for_faces(v, f, target_faces)
    longest = _longest_edge(v, f) if split_long_edges else 0.0
    if longest > LONG_EDGE * h:
        split = split_face_count(v, f, 2.0 * h)
        if split > MAX_SPLIT_FACES:
            raise MeshError("resample_failed", f"The mesh's longest triangle edges are {longest / h:.0f} times the "
                            f"edge length of {target_faces} faces on its area; resampling it would take about {split:.2g} "
                            "faces (a needle or a shape stretched far along one axis).")
        v, f = trimesh.remesh.subdivide_to_size(v, f, max_edge=2.0 * h, max_iter=12)
        v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
    u, g = gpytoolbox.remesh_botsch(v, f.astype(np.int32), iterations, h, True)
    return np.asarray(u, np.float64), np.asarray(g, np.int64)
