"""Sparse Cholesky factor of a symmetric positive (semi)definite matrix, reused for many solves."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from cholespy import CholeskySolverD, MatrixType


class Factor:
    """Sparse Cholesky (CHOLMOD via cholespy) with a tiny diagonal shift so gauge freedoms stay solvable."""

    def __init__(self, K: sp.spmatrix):
        n = K.shape[0]
        self.n = n
        if n == 0:
            return
        shift = 1e-10 * max(float(K.diagonal().mean()), 1e-300)
        K = (sp.csr_matrix(K) + shift * sp.identity(n, format="csr")).tocoo()
        self._chol = CholeskySolverD(n, K.row.astype(np.int32), K.col.astype(np.int32), K.data.astype(np.float64), MatrixType.COO)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(rhs, dtype=np.float64)
        x = np.empty_like(b)
        if self.n:
            self._chol.solve(b, x)
        return x
