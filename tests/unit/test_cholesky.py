"""Sparse Cholesky of the far-field Reynolds block (hipwear.cholesky) against dense NumPy twins."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from hipwear._kernels import cholesky as kern
from hipwear.cholesky import ScaledSymmetricSolver, SparseCholesky, grid_elimination_rank


def _grid_spd(n0: int, n1: int, seed: int) -> sp.csr_matrix:
    """A five-point operator with random positive face weights plus a positive diagonal (SPD)."""
    rng = np.random.default_rng(seed)
    size = n0 * n1
    idx = np.arange(size).reshape(n0, n1)
    a, b = (
        np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()]),
        np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()]),
    )
    w = rng.uniform(0.1, 10.0, a.size)
    rows, cols = np.concatenate([a, b]), np.concatenate([b, a])
    lap = sp.coo_matrix((np.concatenate([-w, -w]), (rows, cols)), (size, size))
    deg = -np.asarray(lap.sum(axis=1)).ravel() + rng.uniform(1e-3, 1.0, size)
    return (lap + sp.diags(deg)).tocsr()


def test_the_factor_equals_numpy_cholesky_in_the_grid_order() -> None:
    c = _grid_spd(9, 7, seed=1)
    rank = grid_elimination_rank(9, 7)
    perm = np.argsort(rank)
    cp = c[perm][:, perm]
    chol = SparseCholesky.from_matrix(cp)
    lower = np.zeros(cp.shape)
    for j in range(chol.n):
        rows = chol.li[chol.lp[j] : chol.lp[j + 1]]
        assert rows[0] == j  # the diagonal first in every column
        lower[rows, j] = chol.lx[chol.lp[j] : chol.lp[j + 1]]
    np.testing.assert_allclose(lower, np.linalg.cholesky(cp.toarray()), rtol=1e-12, atol=1e-12)


def test_the_elimination_tree_is_the_first_subdiagonal_entry_of_each_column() -> None:
    c = _grid_spd(6, 6, seed=2).tocsc()
    parent = np.empty(36, dtype=np.int64)
    counts = np.empty(36, dtype=np.int64)
    kern.symbolic(c.indptr.astype(np.int64), c.indices.astype(np.int64), parent, counts)
    lower = np.linalg.cholesky(c.toarray())
    for j in range(36):
        below = np.flatnonzero(np.abs(lower[j + 1 :, j]) > 1e-14) + j + 1
        assert parent[j] == (below[0] if below.size else -1)
        assert counts[j] == 1 + below.size  # no accidental cancellation in this matrix


def test_solves_match_dense_solves_for_one_and_several_right_hand_sides() -> None:
    c = _grid_spd(12, 10, seed=3)
    chol = SparseCholesky.from_matrix(c)
    # the L^T solve sums each column in two interleaved partial sums: odd and even lengths both occur
    assert set(np.diff(chol.lp) % 2) == {0, 1}
    rng = np.random.default_rng(4)
    b1, b3 = rng.normal(size=120), rng.normal(size=(120, 3))
    np.testing.assert_allclose(chol.solve(b1), np.linalg.solve(c.toarray(), b1), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(chol.solve(b3), np.linalg.solve(c.toarray(), b3), rtol=1e-10, atol=1e-12)


def test_the_column_innermost_solve_equals_the_column_by_column_solve() -> None:
    """kern.solve_rows_in_place (many columns, L read once) against kern.solve_in_place: the same
    operations per column, up to the rounding of fused multiply-adds (safe fastmath)."""
    c = _grid_spd(13, 11, seed=12)
    chol = SparseCholesky.from_matrix(c)
    b = np.random.default_rng(13).normal(size=(143, 7))
    by_column = b.copy()
    kern.solve_in_place(chol.lp, chol.li, chol.lx, by_column)
    innermost = b.copy()
    kern.solve_rows_in_place(chol.lp, chol.li, chol.lx, innermost)
    np.testing.assert_allclose(innermost, by_column, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(innermost, np.linalg.solve(c.toarray(), b), rtol=1e-10, atol=1e-12)


def test_the_scaled_solver_inverts_minus_diag_s_times_c_on_a_subset_of_the_grid() -> None:
    """As in the preconditioner: a block of some grid nodes, A = -diag(s) C, the grid's order."""
    n0, n1 = 11, 9
    c_full = _grid_spd(n0, n1, seed=5)
    rng = np.random.default_rng(6)
    nodes = np.sort(rng.choice(n0 * n1, size=60, replace=False))
    c = c_full[nodes][:, nodes].tocoo()
    s = rng.uniform(0.2, 1.0, nodes.size)
    a = sp.coo_matrix((-s[c.row] * c.data, (c.row, c.col)), shape=c.shape)
    solver = ScaledSymmetricSolver(a.row, a.col, a.data, s, grid_elimination_rank(n0, n1)[nodes])
    b = rng.normal(size=(nodes.size, 2))
    np.testing.assert_allclose(solver.solve(b), np.linalg.solve(a.toarray(), b), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(solver.solve(b[:, 0]), np.linalg.solve(a.toarray(), b[:, 0]), rtol=1e-10)


def test_a_matrix_that_is_not_positive_definite_is_refused() -> None:
    c = _grid_spd(5, 5, seed=7).toarray()
    c[12, 12] = -1.0
    with pytest.raises(np.linalg.LinAlgError, match="positive definite"):
        SparseCholesky.from_matrix(sp.csr_matrix(c))


def test_the_grid_order_is_a_permutation_with_less_fill_than_the_natural_one() -> None:
    rank = grid_elimination_rank(31, 31)
    assert np.array_equal(np.sort(rank), np.arange(31 * 31))
    c = _grid_spd(31, 31, seed=8)
    perm = np.argsort(rank)
    ordered = SparseCholesky.from_matrix(c[perm][:, perm]).nnz
    natural = SparseCholesky.from_matrix(c).nnz  # banded: about n^3 / 2
    assert ordered < 0.5 * natural


def test_an_empty_block_solves_to_empty_arrays() -> None:
    empty = np.zeros(0, dtype=np.int64)
    solver = ScaledSymmetricSolver(empty, empty, np.zeros(0), np.zeros(0), empty)
    assert solver.solve(np.zeros(0)).shape == (0,)
    assert solver.solve(np.zeros((0, 3))).shape == (0, 3)
