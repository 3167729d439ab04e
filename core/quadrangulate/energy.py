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


def gradient_system(grads: np.ndarray, area: np.ndarray, wedge_of_corner: np.ndarray, num_wedges: int, jac: np.ndarray, weight: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """Rows (s_x, s_y, t_x, t_y) per face times sqrt(w·area); columns (s, t) per wedge."""
    m = len(area)
    sq = np.sqrt(np.maximum(area * weight, 0.0))
    rows, cols, vals = [], [], []
    for comp in (0, 1):  # s, t
        for axis in (0, 1):  # x, y
            rows.append(np.repeat(4 * np.arange(m) + 2 * comp + axis, 3))
            cols.append((2 * wedge_of_corner + comp).ravel())
            vals.append((grads[:, :, axis] * sq[:, None]).ravel())
    G = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(4 * m, 2 * num_wedges)).tocsr()
    b = (jac.reshape(m, 4) * sq[:, None]).ravel()
    return G, b


def signed_uv_areas(uv: np.ndarray) -> np.ndarray:
    """Twice the signed area of each parametric triangle (m,3,2)."""
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
