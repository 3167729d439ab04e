"""The parametrization energy on per-wedge (s,t): P1 gradients measured in each face's target frame."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def local_corners(V: np.ndarray, F: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(m,3,2) corner positions in each face's (x, y) basis, corner 0 at the origin."""
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    P = np.zeros((len(F), 3, 2))
    P[:, 1] = np.stack([(e1 * x).sum(1), (e1 * y).sum(1)], 1)
    P[:, 2] = np.stack([(e2 * x).sum(1), (e2 * y).sum(1)], 1)
    return P


def basis_gradients(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m,3,2) gradients of the three barycentric functions, and the (m,) areas."""
    d = np.roll(P, -1, axis=1)  # P_{i+1}
    opp = np.roll(P, -2, axis=1) - d  # P_{i+2} - P_{i+1}
    double_area = (P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1]) - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0])
    grads = np.stack([-opp[..., 1], opp[..., 0]], axis=-1) / np.maximum(double_area, 1e-300)[:, None, None]
    return grads, 0.5 * double_area


def wedge_normal_equations(
    grads: np.ndarray, area: np.ndarray, wedge_of_corner: np.ndarray, num_wedges: int, frames: np.ndarray, weight: np.ndarray, align_weight: np.ndarray
) -> tuple[sp.csr_matrix, np.ndarray]:
    """Normal equations (M, r) on interleaved per-wedge (s, t): E = zᵀMz − 2rᵀz + const.

    Measured in each face's target frame (u, v) = columns of ``frames``: the size terms
    (∇s·u − 1)² + (∇t·v − 1)² and, weighted by ``align_weight``, the alignment terms
    (∇s·v)² + (∇t·u)² (an iso-line of s must run along v, of t along u; per face), times
    w_f · area_f / |det(u, v)|. With weight 1 and an orthonormal frame this is
    area ‖∇(s,t) − J‖²; a larger alignment weight lets sizes absorb the field's curl first.
    """
    u, v = frames[:, :, 0], frames[:, :, 1]
    c = weight * area / np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    gu = np.einsum("fia,fa->fi", grads, u)  # (m,3) g_i · u
    gv = np.einsum("fia,fa->fi", grads, v)
    outer = lambda a, b: a[:, :, None] * b[:, None, :]
    aw = np.broadcast_to(np.asarray(align_weight, dtype=np.float64), c.shape)[:, None, None]
    ks = c[:, None, None] * (outer(gu, gu) + aw * outer(gv, gv))
    kt = c[:, None, None] * (aw * outer(gu, gu) + outer(gv, gv))
    wi = np.repeat(wedge_of_corner, 3, axis=1).ravel()
    wj = np.tile(wedge_of_corner, (1, 3)).ravel()
    n = 2 * num_wedges
    M = sp.coo_matrix(
        (np.concatenate([ks.ravel(), kt.ravel()]), (np.concatenate([2 * wi, 2 * wi + 1]), np.concatenate([2 * wj, 2 * wj + 1]))),
        shape=(n, n),
    ).tocsr()
    r = np.zeros(n)
    np.add.at(r, (2 * wedge_of_corner).ravel(), (c[:, None] * gu).ravel())
    np.add.at(r, (2 * wedge_of_corner + 1).ravel(), (c[:, None] * gv).ravel())
    return M, r


def signed_uv_areas(uv: np.ndarray) -> np.ndarray:
    """Twice the signed area of each parametric triangle (m,3,2)."""
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
