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
#: rows of Z that at least this share of the column blocks reach (the separators near the elimination tree's
#: root) are multiplied as one dense matrix; the others, each reached by a few blocks, as a sparse one
DENSE_ROW_SHARE = 0.5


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
        if self.n == 0 or m == 0:
            return np.zeros((m, m))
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
        return _scaled_gram(rows_of, z_of, starts, self._Dinv, m)


def _scaled_gram(rows_of: list[np.ndarray], z_of: list[np.ndarray], starts: list[int], d_inv: np.ndarray, m: int) -> np.ndarray:
    """Zᵀ D⁻¹ Z (m, m) from Z's column blocks: block b is ``z_of[b]`` (len(rows_of[b]), k) on the sorted rows
    ``rows_of[b]`` and the columns from ``starts[b]``.

    A row near the elimination tree's root is in nearly every block's reach, and one far from it in a few.
    So the rows most blocks reach make one dense (rows, m) matrix for a single BLAS product, and the rest one
    sparse matrix whose product costs only its few entries per row. The blocks are freed as they are copied.
    """
    n = len(d_inv)
    reached = np.bincount(np.concatenate(rows_of), minlength=n)
    dense_rows = np.nonzero(reached >= DENSE_ROW_SHARE * len(rows_of))[0]
    dense_at = np.full(n, -1, np.int64)
    dense_at[dense_rows] = np.arange(len(dense_rows))
    dense = np.zeros((len(dense_rows), m))
    rows_s, cols_s, vals_s = [], [], []
    for b in range(len(z_of)):
        rows, z = rows_of[b], z_of[b]
        cols = np.arange(starts[b], starts[b] + z.shape[1])
        in_dense = dense_at[rows] >= 0
        dense[dense_at[rows[in_dense]][:, None], cols] = z[in_dense]
        sparse_rows = rows[~in_dense]
        rows_s.append(np.repeat(sparse_rows, len(cols)))
        cols_s.append(np.tile(cols, len(sparse_rows)))
        vals_s.append(z[~in_dense].ravel())
        z_of[b] = None
    Z = sp.csr_matrix((np.concatenate(vals_s), (np.concatenate(rows_s), np.concatenate(cols_s))), shape=(n, m))
    del rows_s, cols_s, vals_s
    out = (Z.T @ (sp.diags(d_inv) @ Z)).toarray()  # D⁻¹ on one side: pivots need not be positive
    out += dense.T @ (dense * d_inv[dense_rows][:, None])
    return 0.5 * (out + out.T)
