"""The Schur preconditioner's block split and far-field matrix kernels against their NumPy twins."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from hipwear._kernels.blocks import compact_rows, row_delta, split_blocks, upper_csc
from hipwear.schur import SchurPreconditioner, _split_blocks
from tests.kernels.gold_blocks import split_blocks_gold, upper_csc_gold


def _partition(rng: np.random.Generator, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    labels = rng.integers(0, 3, size)
    labels[-3:] = 1  # the eccentricity unknowns belong to z
    return tuple(np.flatnonzero(labels == g) for g in range(3))  # type: ignore[return-value]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_split_blocks_equals_the_numpy_split_exactly(seed: int) -> None:
    """Every block's rows, columns and values, in the same order, and the same compressed rows
    (the arrays the CSR products then sum in the same order: bit-identical preconditioners)."""
    rng = np.random.default_rng(seed)
    size = 150
    jac = sp.random(size, size, density=0.06, random_state=seed, format="csr")
    jac.setdiag(1.0 + rng.random(size))
    f, z, c = _partition(rng, size)
    got = dict(zip(("ff", "fz", "zz", "fc", "zf", "zc"), _split_blocks(jac.copy(), f, z, c), strict=True))
    gold = split_blocks_gold(jac, f, z, c)
    for name, arrays in gold.items():
        for a, b in zip(got[name], arrays, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=name)
    assert sum(got[name][2].size for name in got) == np.count_nonzero(np.isin(jac.tocoo().row, np.r_[f, z]))


def test_split_blocks_skips_rows_and_columns_outside_the_groups() -> None:
    """Entries of the c rows (identities) and of ungrouped indices appear in no block."""
    jac = sp.csr_matrix(np.arange(1.0, 17.0).reshape(4, 4))
    group = np.array([0, 1, 2, -1], dtype=np.int64)
    pos = np.zeros(4, dtype=np.int64)
    ff, fz, zz, fc, zf, zc = split_blocks(
        jac.indptr.astype(np.int64), jac.indices.astype(np.int64), jac.data, group, pos, 1, 1
    )
    assert (ff[2].tolist(), fz[2].tolist(), zz[2].tolist()) == ([1.0], [2.0], [6.0])
    assert (fc[2].tolist(), zf[2].tolist(), zc[2].tolist()) == ([3.0], [5.0], [7.0])
    assert fc[0].tolist() == [0, 1] and zf[0].tolist() == [0, 1]


def test_upper_csc_equals_the_stable_sort_exactly() -> None:
    rng = np.random.default_rng(5)
    n = 80
    dense = sp.random(n, n, density=0.1, random_state=5).toarray()
    dense = dense + dense.T + np.eye(n)
    coo = sp.coo_matrix(dense)
    scale = rng.uniform(0.5, 2.0, n)
    inv = rng.permutation(n).astype(np.int64)
    row, col = coo.row.astype(np.int64), coo.col.astype(np.int64)
    for a, b in zip(
        upper_csc(row, col, coo.data, scale, inv), upper_csc_gold(row, col, coo.data, scale, inv), strict=True
    ):
        np.testing.assert_array_equal(a, b)


def test_an_unsorted_window_is_refused_with_a_clear_error() -> None:
    """The one-pass split needs ascending groups; the solver's windows are sorted by construction."""
    m = 20
    jac = sp.identity(m + 3, format="csr")
    window = np.array([7, 3, 9], dtype=np.int64)
    with pytest.raises(ValueError, match="z indices must be ascending"):
        SchurPreconditioner(jac, window, np.zeros(3, bool), np.zeros((3, 3)), np.zeros(0, np.int64), m, True)


@pytest.mark.parametrize("seed", [0, 1])
def test_compact_rows_equals_scipys_row_then_column_indexing(seed: int) -> None:
    """compact_rows gives scipy's d_h[rows][:, cols] with cols its distinct used columns: the same
    columns, compressed rows, entries and entry order (repeated columns in a row kept apart), so
    the dense elastic block's sparse-dense product sums in the same order."""
    rng = np.random.default_rng(seed)
    n_rows, n_cols = 120, 500
    counts = rng.integers(0, 14, n_rows)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    indices = rng.integers(0, n_cols, int(indptr[-1])).astype(np.int64)
    indices[1] = indices[0] if counts[0] >= 2 else indices[1]  # a repeated column in a row
    data = rng.standard_normal(indices.size)
    mat = sp.csr_matrix((data, indices, indptr), shape=(n_rows, n_cols))
    rows = np.sort(rng.choice(n_rows, 40, replace=False)).astype(np.int64)
    cols, ptr, idx, val = compact_rows(
        mat.indptr.astype(np.int64), mat.indices.astype(np.int64), mat.data, rows, n_cols
    )
    picked = mat[rows]
    np.testing.assert_array_equal(cols, np.unique(picked.indices))
    ref = picked[:, cols]
    np.testing.assert_array_equal(ptr, ref.indptr)
    np.testing.assert_array_equal(idx, ref.indices)
    np.testing.assert_array_equal(val, ref.data)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_row_delta_equals_the_scipy_sum_of_its_parts(seed: int) -> None:
    """row_delta gives, entry for entry, the row update's delta as scipy's sparse algebra builds it
    (rows of new minus old; outside the window only the kept columns; window rows plus their
    elastic change over the window columns): the same canonical rows and values, no zeros."""
    rng = np.random.default_rng(seed)
    size = 300

    def local() -> sp.csr_matrix:
        mat = sp.random(size, size, density=0.02, random_state=rng, format="csr")
        mat.data = np.round(mat.data * 8) / 8  # some entries equal in both: exact zeros in the change
        return mat

    old, new = local(), local()
    new = sp.csr_matrix(sp.vstack([new[:5], old[5], new[6:]]))  # row 5 does not change at all
    win_cols = np.sort(rng.choice(np.arange(6, size), 40, replace=False)).astype(np.int64)
    keep = np.ones(size, dtype=bool)
    keep[win_cols[::2]] = False  # the window's non-cavitated columns
    rows = np.unique(np.concatenate([[5], rng.choice(size, 25, replace=False), win_cols[:6]])).astype(
        np.int64
    )
    in_window = np.isin(rows, win_cols)
    elastic = rng.standard_normal((int(in_window.sum()), win_cols.size))
    elastic[:, 3] = 0.0  # an elastic column that does not change
    indptr, indices, data = row_delta(
        new.indptr,
        new.indices,
        new.data,
        old.indptr,
        old.indices,
        old.data,
        rows,
        in_window,
        keep,
        elastic,
        win_cols,
    )
    change = new[rows] - old[rows]
    gold = sp.diags(in_window.astype(float)) @ change + sp.diags((~in_window).astype(float)) @ (
        change @ sp.diags(keep.astype(float))
    )
    at = np.flatnonzero(in_window)
    gold = gold + sp.csr_matrix(
        (elastic.ravel(), (np.repeat(at, win_cols.size), np.tile(win_cols, at.size))), shape=gold.shape
    )
    gold = sp.csr_matrix(gold)
    gold.eliminate_zeros()
    gold.sort_indices()
    np.testing.assert_array_equal(indptr, gold.indptr)
    np.testing.assert_array_equal(indices, gold.indices)
    np.testing.assert_array_equal(data, gold.data)
    five = int(np.flatnonzero(rows == 5)[0])
    assert indptr[five + 1] == indptr[five]  # the unchanged row: no (zero) entries
    assert np.all(data != 0.0) and in_window.any() and (~in_window).any()


def test_a_single_precision_far_field_solves_to_single_precision() -> None:
    """``far_single`` (the semi-system's SuperLU far field) factorises in float32 and solves to
    about float32's rounding of the double-precision factorisation's solution, in double."""
    rng = np.random.default_rng(4)
    m = 400
    local = sp.random(m + 3, m + 3, density=0.01, random_state=rng, format="csr")
    jac = sp.csr_matrix(local + sp.diags(4.0 + rng.random(m + 3)))  # diagonally dominant, nonsymmetric
    cavitated = np.sort(rng.choice(m, 30, replace=False)).astype(np.int64)
    jac = sp.lil_matrix(jac)
    for c in cavitated:  # identity rows, as the semismooth system's cavitated nodes
        jac.rows[c], jac.data[c] = [int(c)], [1.0]
    jac = sp.csr_matrix(jac)
    args = (jac, np.zeros(0, np.int64), np.zeros(0, bool), np.zeros((0, 0)), cavitated, m)
    double = SchurPreconditioner(*args, exact_border=False)
    single = SchurPreconditioner(*args, exact_border=False, far_single=True)
    b = rng.standard_normal(m + 3)
    x_d, x_s = double.solve(b), single.solve(b)
    assert x_s.dtype == np.float64
    err = np.max(np.abs(x_s - x_d)) / np.max(np.abs(x_d))
    assert 0.0 < err < 1e-5
    np.testing.assert_allclose(jac @ x_d, b, rtol=0, atol=1e-10 * np.abs(b).max())
    many = single.solve_many(np.column_stack([b, 2 * b]))
    np.testing.assert_allclose(many[:, 0], x_s, rtol=0, atol=1e-12 * np.abs(x_s).max())
    assert single.nbytes < double.nbytes
