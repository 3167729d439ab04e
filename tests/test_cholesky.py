"""core.linalg.cholesky.Factor: solves, the quadratic form Bᵀ A⁻¹ B, and the Woodbury update built on it."""
import numpy as np
import pytest
import scipy.sparse as sp

from core.linalg.cholesky import INVERSE_FORM_BLOCK, Factor
from core.quadrangulate import rounding
from core.quadrangulate.rounding import solve_perturbed


def grid_laplacian(n: int) -> sp.csr_matrix:
    """Graph Laplacian of an n × n grid: positive semidefinite, constants in its null space."""
    path = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tolil()
    path[0, 0] = path[-1, -1] = 1
    eye = sp.identity(n)
    return (sp.kron(path, eye) + sp.kron(eye, path)).tocsr()


@pytest.fixture
def spd():
    rng = np.random.default_rng(0)
    L = grid_laplacian(20)
    return (L + sp.diags(rng.uniform(0.1, 1.0, L.shape[0]))).tocsr()


def test_solves_match_a_dense_solve(spd):
    rng = np.random.default_rng(1)
    factor = Factor(spd)
    b = rng.normal(size=spd.shape[0])
    B = rng.normal(size=(spd.shape[0], 5))
    # rtol 1e-7, not 1e-9: the factor is of A + 1e-10·mean(diag)·I
    np.testing.assert_allclose(factor.solve(b), np.linalg.solve(spd.toarray(), b), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(factor.solve(B), np.linalg.solve(spd.toarray(), B), rtol=1e-7, atol=1e-9)


def test_a_semidefinite_matrix_is_solved_up_to_its_null_space():
    L = grid_laplacian(15)
    b = np.random.default_rng(2).normal(size=L.shape[0])
    b -= b.mean()  # in the range of L
    x = Factor(L).solve(b)
    assert np.abs(L @ x - b).max() < 1e-6 * np.abs(b).max()


def test_inverse_form_is_bt_ainv_b_across_several_blocks(spd):
    rng = np.random.default_rng(3)
    n = spd.shape[0]
    m = 2 * INVERSE_FORM_BLOCK + 5  # three blocks, the last one short
    B = sp.random(n, m, density=0.02, random_state=4, format="csc") + sp.csc_matrix((np.ones(m), (rng.integers(0, n, m), np.arange(m))), shape=(n, m))
    expected = B.T.toarray() @ np.linalg.solve(spd.toarray(), B.toarray())
    got = Factor(spd).inverse_form(B)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_array_equal(got, got.T)


def test_inverse_form_of_local_columns_mixes_dense_and_sparse_rows():
    """Columns each on one grid node: the separators near the tree's root are reached by every block (the dense
    product), the nodes far from them by a few (the sparse one); both parts must add up to Bᵀ A⁻¹ B."""
    A = (grid_laplacian(40) + sp.identity(1600)).tocsr()
    m = 10 * INVERSE_FORM_BLOCK
    B = sp.csc_matrix((np.ones(m), (np.random.default_rng(6).choice(1600, m, replace=False), np.arange(m))), shape=(1600, m))
    expected = B.T.toarray() @ np.linalg.solve(A.toarray(), B.toarray())
    got = Factor(A).inverse_form(B)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-10 * np.abs(expected).max())
    np.testing.assert_array_equal(got, got.T)


def _check_perturbed_solve(K: sp.csr_matrix, dK: sp.csr_matrix, n_y: int, rng: np.random.Generator) -> None:
    """solve_perturbed from K's factor gives the continuous unknowns of K + dK exactly, the integer ones kept."""
    rhs = rng.normal(size=K.shape[0])
    w = rng.integers(-3, 4, size=K.shape[0] - n_y).astype(float)
    z = solve_perturbed(Factor(K[:n_y, :n_y]), K, dK, rhs, n_y, w)
    A = (K + dK).toarray()
    y = np.linalg.solve(A[:n_y, :n_y], rhs[:n_y] - A[:n_y, n_y:] @ w)
    np.testing.assert_allclose(z[:n_y], y, rtol=1e-8, atol=1e-9)
    np.testing.assert_array_equal(z[n_y:], w)


def test_woodbury_update_matches_solving_the_changed_system(spd):
    """solve_perturbed: continuous unknowns of K + dK with a local dK, from K's factor only."""
    rng = np.random.default_rng(5)
    n_y = spd.shape[0] - 6
    rows = rng.choice(n_y, 9, replace=False)
    local = rng.normal(size=(9, 9))
    dK = sp.csr_matrix(((local @ local.T).ravel(), (np.repeat(rows, 9), np.tile(rows, 9))), shape=spd.shape)
    _check_perturbed_solve(spd, dK, n_y, rng)


def test_a_perturbation_of_most_rows_is_solved_by_a_new_factor(spd):
    """solve_perturbed where dK touches more rows than the Woodbury update is cheap for: the same exact solution."""
    rng = np.random.default_rng(7)
    n_y = spd.shape[0] - 6
    rows = np.arange(0, n_y, 2)  # half the rows, far above WOODBURY_MAX_SHARE
    assert len(rows) > rounding.WOODBURY_MAX_SHARE * n_y
    dK = sp.csr_matrix((rng.uniform(1.0, 5.0, len(rows)), (rows, rows)), shape=spd.shape)
    _check_perturbed_solve(spd, dK, n_y, rng)
