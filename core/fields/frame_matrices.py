"""Per-face frame matrices A_f = [u_f v_f], made usable: positively oriented and non-degenerate.

v is flipped where (u, v) is clockwise (a frame vector has π-symmetry, so this is the same
frame); near-parallel or zero-length pairs are replaced by an orthogonal pair of the same size.
Both the field's singularities and the quadrangulator's target Jacobians start from these.
"""
from __future__ import annotations

import numpy as np

from core.errors import MeshError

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
