"""Stage 5: least squares with greedy rounding of the integer unknowns.

Unknowns z = [y continuous | w integer]. The continuous block K_yy is factorised once; the
integer unknowns are handled through the dense Schur complement S = K_ww − K_wy K_yy⁻¹ K_yw
(a few hundred to a few thousand unknowns), on which greedy rounding is cheap: each round
fixes the batch of free unknowns closest to an integer and re-solves the rest exactly.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: share of the still-free integer unknowns rounded per round
BATCH_FRACTION = 0.125
#: columns of K_yw solved at once when forming the Schur complement (memory bound)
BLOCK = 128


class Factor:
    """A sparse SPD factorisation with a tiny diagonal shift (so gauge freedoms stay solvable)."""

    def __init__(self, K: sp.spmatrix):
        K = sp.csc_matrix(K)
        shift = 1e-10 * max(float(K.diagonal().mean()) if K.shape[0] else 1.0, 1e-300)
        self._lu = spla.splu(
            (K + shift * sp.identity(K.shape[0], format="csc")).tocsc(),
            permc_spec="MMD_AT_PLUS_A",
            options={"SymmetricMode": True},
            diag_pivot_thresh=0.0,
        )

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._lu.solve(np.asarray(rhs, dtype=np.float64))


def normal_equations(A: sp.csr_matrix, b: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    At = A.T.tocsr()
    return (At @ A).tocsr(), At @ b


def solve_rounded(K: sp.csr_matrix, rhs: np.ndarray, n_y: int, check_time=lambda: None) -> tuple[np.ndarray, Factor, dict]:
    """Minimise with the unknowns from ``n_y`` on integer; returns z, the K_yy factor, a report."""
    n_z = K.shape[0]
    Kyy = K[:n_y, :n_y]
    factor = Factor(Kyy)
    check_time()
    by, bw = rhs[:n_y], rhs[n_y:]
    y0 = factor.solve(by)
    n_w = n_z - n_y
    report = {"integer_unknowns": int(n_w), "rounding_rounds": 0}
    if n_w == 0:
        return y0, factor, report
    Kyw = K[:n_y, n_y:].tocsc()
    Kww = K[n_y:, n_y:].toarray()
    schur = Kww.copy()
    for start in range(0, n_w, BLOCK):
        block = Kyw[:, start : start + BLOCK].toarray()
        schur[:, start : start + BLOCK] -= Kyw.T @ factor.solve(block)
        check_time()
    schur = 0.5 * (schur + schur.T)
    g = bw - Kyw.T @ y0
    w = np.zeros(n_w)
    free = np.ones(n_w, dtype=bool)
    rounds = 0
    while free.any():
        fixed = ~free
        F = np.nonzero(free)[0]
        r = g[F] - schur[np.ix_(F, np.nonzero(fixed)[0])] @ w[fixed]
        S_FF = schur[np.ix_(F, F)] + 1e-12 * np.abs(np.diag(schur)).max() * np.eye(len(F))
        wf = np.linalg.solve(S_FF, r)
        dist = np.abs(wf - np.rint(wf))
        take = np.argsort(dist, kind="stable")[: max(1, int(np.ceil(BATCH_FRACTION * len(F))))]
        w[F[take]] = np.rint(wf[take])
        free[F[take]] = False
        rounds += 1
        check_time()
    report["rounding_rounds"] = rounds
    y = factor.solve(by - Kyw @ w)
    return np.concatenate([y, w]), factor, report


def solve_continuous(K: sp.csr_matrix, rhs: np.ndarray, n_y: int, w: np.ndarray) -> np.ndarray:
    """Re-solve the continuous unknowns with the integer ones fixed (after reweighting)."""
    factor = Factor(K[:n_y, :n_y])
    y = factor.solve(rhs[:n_y] - K[:n_y, n_y:] @ w)
    return np.concatenate([y, w])
