"""The least-squares operator of Σ_f w_f area_f ‖∇(s,t)_f − J_f‖² on per-wedge (s,t)."""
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


def wedge_normal_equations(grads: np.ndarray, area: np.ndarray, wedge_of_corner: np.ndarray, num_wedges: int, jac: np.ndarray, weight: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """Normal equations (M, r) of the energy on interleaved per-wedge (s, t): E = zᵀMz − 2rᵀz + c.

    M is the weighted P1 stiffness matrix, the same for s and t (so it is assembled once per
    corner pair and repeated for both coordinates); r_w = Σ_f w_f area_f (∇B_w · J_f rows).
    """
    wa = area * weight
    k = np.einsum("fia,fja->fij", grads, grads) * wa[:, None, None]  # (m,3,3)
    wi = np.repeat(wedge_of_corner, 3, axis=1).ravel()
    wj = np.tile(wedge_of_corner, (1, 3)).ravel()
    vals = k.ravel()
    rows = np.concatenate([2 * wi, 2 * wi + 1])
    cols = np.concatenate([2 * wj, 2 * wj + 1])
    n = 2 * num_wedges
    M = sp.coo_matrix((np.concatenate([vals, vals]), (rows, cols)), shape=(n, n)).tocsr()
    proj = np.einsum("fia,fca->fic", grads, jac) * wa[:, None, None]  # (m,3 corners,2 coords)
    r = np.zeros(n)
    np.add.at(r, (2 * wedge_of_corner[:, :, None] + np.arange(2)).ravel(), proj.ravel())
    return M, r


def signed_uv_areas(uv: np.ndarray) -> np.ndarray:
    """Twice the signed area of each parametric triangle (m,3,2)."""
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
