"""Numba kernels for solves with an explicit sparse factor P A Pᵀ = L D Lᵀ (see :mod:`core.linalg.cholesky`).

L is unit lower triangular, its strict part in CSC arrays (Lp, Li, Lx). Every row index i of
column j of L is an ancestor of j in the elimination tree (parent[j] = the smallest such i),
so the rows that a forward substitution from a sparse right-hand side can reach are the
tree paths from its non-zero rows to the root, and only those columns of L need visiting.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def elimination_tree(Lp, Li, n):
    """parent[j] = smallest row index below the diagonal in column j of L, or -1 at a root."""
    parent = np.full(n, -1, np.int64)
    for j in range(n):
        best = n
        for p in range(Lp[j], Lp[j + 1]):
            if Li[p] < best:
                best = Li[p]
        if best < n:
            parent[j] = best
    return parent


@njit(cache=True)
def solve_vector(Lp, Li, Lx, Dinv, x):
    """x <- (L D Lᵀ)⁻¹ x in place (x already permuted)."""
    n = len(x)
    for j in range(n):
        xj = x[j]
        if xj != 0.0:
            for p in range(Lp[j], Lp[j + 1]):
                x[Li[p]] -= Lx[p] * xj
    for j in range(n):
        x[j] *= Dinv[j]
    for j in range(n - 1, -1, -1):
        s = x[j]
        for p in range(Lp[j], Lp[j + 1]):
            s -= Lx[p] * x[Li[p]]
        x[j] = s


@njit(cache=True)
def solve_rows(Lp, Li, Lx, Dinv, X):
    """X <- (L D Lᵀ)⁻¹ X in place, X (n, k) row-major: the k right-hand sides share each pass over L."""
    n, k = X.shape
    for j in range(n):
        for p in range(Lp[j], Lp[j + 1]):
            i = Li[p]
            l = Lx[p]
            for c in range(k):
                X[i, c] -= l * X[j, c]
    for j in range(n):
        d = Dinv[j]
        for c in range(k):
            X[j, c] *= d
    for j in range(n - 1, -1, -1):
        for p in range(Lp[j], Lp[j + 1]):
            i = Li[p]
            l = Lx[p]
            for c in range(k):
                X[j, c] -= l * X[i, c]


@njit(cache=True)
def reach(parent, Bp, Bi, first, last, mark, stamp):
    """Sorted rows reachable from the non-zeros of columns first..last-1 of B (CSC, rows permuted).

    ``mark`` is a work array of the factor's size; rows are marked with ``stamp`` (use a new
    stamp per call, so the array never needs clearing).
    """
    out = np.empty(len(parent), np.int64)
    top = 0
    for c in range(first, last):
        for q in range(Bp[c], Bp[c + 1]):
            r = Bi[q]
            while r >= 0 and mark[r] != stamp:
                mark[r] = stamp
                out[top] = r
                top += 1
                r = parent[r]
    return np.sort(out[:top])


@njit(cache=True)
def forward_on_rows(Lp, Li, Lx, Bp, Bi, Bx, first, rows, W):
    """Z = L⁻¹ B[:, first:first+k] restricted to ``rows`` (its reach, where Z is non-zero).

    W is a zeroed (n, k) work array, left zeroed on return; returns Z as (len(rows), k).
    """
    k = W.shape[1]
    for c in range(k):
        for q in range(Bp[first + c], Bp[first + c + 1]):
            W[Bi[q], c] += Bx[q]
    for j in rows:
        for p in range(Lp[j], Lp[j + 1]):
            i = Li[p]
            l = Lx[p]
            for c in range(k):
                W[i, c] -= l * W[j, c]
    Z = np.empty((len(rows), k))
    for a in range(len(rows)):
        j = rows[a]
        for c in range(k):
            Z[a, c] = W[j, c]
            W[j, c] = 0.0
    return Z
