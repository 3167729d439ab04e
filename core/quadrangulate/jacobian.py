"""Stage 1: the target Jacobians A_f^{-1} / scale from the frame matrices A_f = [u_f v_f].

The frame matrices come usable from :func:`core.fields.frame_matrices.frame_matrices`; in faces
on the boundary the frame is rotated here so that the nearer of u, v lies exactly along the
boundary edge, and the global scale is chosen.
"""
from __future__ import annotations

import numpy as np

from core.errors import MeshError

#: the scale multiplies the field's edge lengths; outside [1/MAX_SCALE, MAX_SCALE] it is a typo, not a size
MAX_SCALE = 1e4
def line_offsets(A: np.ndarray, faces: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Signed angle in [-π/2, π/2) from each (k,2) direction to the nearer of u, v of its face
    (as lines, so ± a vector counts the same)."""
    ang_d = np.arctan2(directions[:, 1], directions[:, 0])
    best = None
    for col in (0, 1):
        vec = A[faces, :, col]
        diff = (np.arctan2(vec[:, 1], vec[:, 0]) - ang_d + np.pi / 2) % np.pi - np.pi / 2
        best = diff if best is None else np.where(np.abs(diff) < np.abs(best), diff, best)
    return best


def snap_to_boundary(A: np.ndarray, boundary_face: np.ndarray, boundary_dir: np.ndarray) -> np.ndarray:
    """Rotate the frames of boundary faces so the nearer of u, v (as a line) is along the edge.

    ``boundary_face`` (k,) face ids, ``boundary_dir`` (k,2) edge directions in those faces' bases.
    A face with two boundary edges is snapped to the first one listed.
    """
    A = A.copy()
    faces, first = np.unique(boundary_face, return_index=True)
    best = line_offsets(A, faces, boundary_dir[first])
    c, s = np.cos(-best), np.sin(-best)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    A[faces] = rot @ A[faces]
    return A


def expected_quads(A: np.ndarray, area: np.ndarray) -> float:
    """Quads a unit-scale parametrization would give: Σ area_f / |det A_f|."""
    return float((area / np.abs(np.linalg.det(A))).sum())


def global_scale(A: np.ndarray, area: np.ndarray, target_faces: int | None, scale: float | None) -> float:
    """The size multiplier: explicit ``scale``, or the one whose expected quad count is ``target_faces``."""
    if scale is not None and target_faces is not None:
        raise MeshError("invalid_parameter", "Give either a scale or a target face count, not both.")
    if scale is not None:
        if not (np.isfinite(scale) and 1 / MAX_SCALE <= scale <= MAX_SCALE):
            raise MeshError("invalid_parameter", f"The scale must be a number from {1 / MAX_SCALE:g} to {MAX_SCALE:g}, not {scale:g}.")
        return float(scale)
    if target_faces is not None:
        if int(target_faces) < 1:
            raise MeshError("invalid_parameter", f"The target face count must be positive, not {target_faces}.")
        return float(np.sqrt(expected_quads(A, area) / float(target_faces)))
    return 1.0


def combed_frames(A: np.ndarray, combing: np.ndarray) -> np.ndarray:
    """A_f R^{c_f}: each frame turned by its combing; its inverse (/ scale) is the target Jacobian."""
    return A @ rotation_powers(combing)


_ROT = np.array([np.linalg.matrix_power(np.array([[0.0, -1.0], [1.0, 0.0]]), k) for k in range(4)])


def rotation_powers(k: np.ndarray) -> np.ndarray:
    """R^k (…,2,2) for integer k, R the +90° rotation (a quarter turn u->v, v->-u of a frame)."""
    return _ROT[np.asarray(k) % 4]
