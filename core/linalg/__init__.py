"""Sparse linear algebra: the LDLᵀ factor with its Schur complement and Woodbury update, and its numba kernels."""
