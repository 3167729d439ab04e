"""Stage 1: per-face frame matrices A_f = [u_f v_f] and the target Jacobians A_f^{-1} / scale.

Frames are made usable first: v is flipped where (u, v) is clockwise (a frame vector has
π-symmetry, so this is the same frame), near-parallel or zero-length pairs are replaced by an
orthogonal pair of the same size, and in faces on the boundary the frame is rotated so that the
nearer of u, v lies exactly along the boundary edge.
"""
from __future__ import annotations

import numpy as np

from core.mesh import MeshError

#: the scale multiplies the field's edge lengths; outside [1/MAX_SCALE, MAX_SCALE] it is a typo, not a size
MAX_SCALE = 1e4
#: frames whose |sin(angle(u, v))| is below this are treated as degenerate and orthogonalised
MIN_SINE = 0.15


def rot90(vec: np.ndarray) -> np.ndarray:
    """Rotate (…,2) vectors by +90°."""
    return np.stack([-vec[..., 1], vec[..., 0]], axis=-1)


def frame_matrices(local_u: np.ndarray, local_v: np.ndarray) -> tuple[np.ndarray, dict]:
    """(m,2,2) matrices with columns u, v, positively oriented and non-degenerate; plus counts."""
    u = np.array(local_u, dtype=np.float64)
    v = np.array(local_v, dtype=np.float64)
    if not (np.isfinite(u).all() and np.isfinite(v).all()):
        raise MeshError("invalid_field", "The frame field contains NaN or infinite values.")
    lu, lv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    positive = np.concatenate([lu[lu > 0], lv[lv > 0]])
    if len(positive) == 0:
        raise MeshError("invalid_field", "Every frame of the field has zero length.")
    typical = float(np.median(positive))
    zero_u = lu <= 1e-9 * typical
    zero_v = lv <= 1e-9 * typical
    both = zero_u & zero_v
    u[both] = (typical, 0.0)
    lu[both] = typical
    zero_u &= ~both
    u[zero_u] = -rot90(v[zero_u])  # keep v, rebuild u clockwise from it
    lu[zero_u] = lv[zero_u]
    zero_v |= both
    det = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    clockwise = det < 0
    v[clockwise] *= -1.0
    det = np.abs(det)
    lv = np.linalg.norm(v, axis=1)
    sine = det / np.maximum(lu * lv, 1e-300)
    bad = zero_v | (sine < MIN_SINE)
    size_v = np.where(zero_v, lu, lv)
    v[bad] = rot90(u[bad]) * (size_v[bad] / lu[bad])[:, None]
    A = np.stack([u, v], axis=2)
    return A, {"frames_flipped_v": int(clockwise.sum()), "frames_degenerate": int(bad.sum())}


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
