"""Sparse LDLᵀ factor of a symmetric positive (semi)definite matrix, reused for many solves.

Fill-reducing order: METIS nested dissection (pymetis). Numeric factor: SciPy's SuperLU in
symmetric mode without pivoting, whose unit lower L and U = D Lᵀ make the LDLᵀ factor of the
reordered matrix. The factor is kept explicit, so besides plain solves it gives the quadratic
form Bᵀ A⁻¹ B of a sparse B cheaply: with P A Pᵀ = L D Lᵀ it equals Zᵀ D⁻¹ Z for
Z = L⁻¹ P B, and a forward substitution from a sparse column only visits the rows its
non-zeros reach in the elimination tree (a tenth of them for the rounding's columns on a
160k-face body, against every row twice for a full solve).
"""
from __future__ import annotations

import numpy as np
import pymetis
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from core.linalg import ldl_kernels as kernels

#: columns of B per forward substitution in :meth:`Factor.inverse_form` (they share each pass
#: over L; wider blocks reach more rows)
INVERSE_FORM_BLOCK = 24


def nested_dissection(A: sp.csr_matrix) -> np.ndarray:
    """METIS fill-reducing order of A's sparsity graph: new position k holds old row order[k]."""
    graph = A.tocsr(copy=True)
    graph.setdiag(0)
    graph.eliminate_zeros()
    if graph.nnz == 0:
        return np.arange(A.shape[0], dtype=np.int64)
    order, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(graph.indptr, graph.indices))
    return np.asarray(order, dtype=np.int64)


class Factor:
    """LDLᵀ of A + εI (ε = 1e-10 · mean diagonal, so gauge freedoms stay solvable)."""

    def __init__(self, K: sp.spmatrix):
        n = K.shape[0]
        self.n = n
        if n == 0:
            return
        shift = 1e-10 * max(float(K.diagonal().mean()), 1e-300)
        A = (sp.csr_matrix(K) + shift * sp.identity(n, format="csr")).tocsr()
        order = nested_dissection(A)
        lu = spla.splu(A[order][:, order].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        if not (np.array_equal(lu.perm_r, np.arange(n)) and np.array_equal(lu.perm_c, np.arange(n))):
            raise RuntimeError("sparse LDLᵀ: SuperLU pivoted off the diagonal; the matrix is not positive semidefinite")
        # one copy at a time next to SuperLU's own factor, which goes before L's parts are copied out
        # (at 200k faces L holds 7M entries: a worker's peak memory is made here)
        self._Dinv = 1.0 / lu.U.diagonal()
        L = lu.L
        del lu
        starts = L.indptr[:-1]
        if not np.array_equal(L.indices[starts], np.arange(n)):
            raise RuntimeError("sparse LDLᵀ: SuperLU's L does not start each column with its unit diagonal")
        strict = np.ones(L.nnz, dtype=bool)
        strict[starts] = False
        self._Lp = L.indptr - np.arange(n + 1, dtype=L.indptr.dtype)
        self._Li = L.indices[strict]
        self._Lx = L.data[strict]
        self._perm = order
        self._parent = None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """A⁻¹ rhs for a vector or a matrix (one right-hand side per column)."""
        b = np.asarray(rhs, dtype=np.float64)
        if self.n == 0:
            return b.copy()
        x = np.ascontiguousarray(b[self._perm])
        if x.ndim == 1:
            kernels.solve_vector(self._Lp, self._Li, self._Lx, self._Dinv, x)
        else:
            kernels.solve_rows(self._Lp, self._Li, self._Lx, self._Dinv, x)
        out = np.empty_like(x)
        out[self._perm] = x
        return out

    def inverse_form(self, B: sp.spmatrix, after_block=lambda: None) -> np.ndarray:
        """Bᵀ A⁻¹ B (dense, B sparse with A's rows) from forward substitutions on the rows they reach.

        ``after_block()`` is called after each block of columns (a time-limit check).
        """
        m = B.shape[1]
        out = np.zeros((m, m))
        if self.n == 0 or m == 0:
            return out
        if self._parent is None:
            self._parent = kernels.elimination_tree(self._Lp, self._Li, self.n)
        Bperm = sp.csc_matrix(B)[self._perm].tocsc()
        Bp, Bi, Bx = Bperm.indptr, Bperm.indices, Bperm.data.astype(np.float64)
        mark = np.full(self.n, -1, np.int64)
        starts = list(range(0, m, INVERSE_FORM_BLOCK))
        work: dict[int, np.ndarray] = {}
        rows_of, z_of = [], []
        for b, first in enumerate(starts):
            k = min(INVERSE_FORM_BLOCK, m - first)
            if k not in work:
                work[k] = np.zeros((self.n, k))
            rows = kernels.reach(self._parent, Bp, Bi, first, first + k, mark, b)
            rows_of.append(rows)
            z_of.append(kernels.forward_on_rows(self._Lp, self._Li, self._Lx, Bp, Bi, Bx, first, rows, work[k]))
            after_block()
        position = np.full(self.n, -1, np.int64)
        for a, first_a in enumerate(starts):
            position[rows_of[a]] = np.arange(len(rows_of[a]))
            scaled = z_of[a] * self._Dinv[rows_of[a]][:, None]  # D⁻¹ on one side: pivots need not be positive
            sa = slice(first_a, first_a + z_of[a].shape[1])
            for b in range(a + 1):
                pos = position[rows_of[b]]
                common = np.nonzero(pos >= 0)[0]
                block = scaled[pos[common]].T @ z_of[b][common]
                if b == a:
                    block = 0.5 * (block + block.T)
                sb = slice(starts[b], starts[b] + z_of[b].shape[1])
                out[sa, sb] = block
                out[sb, sa] = block.T
            position[rows_of[a]] = -1
        return out
