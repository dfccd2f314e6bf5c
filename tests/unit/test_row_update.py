"""Woodbury row replacement of a factorised matrix (hipwear.row_update)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from hipwear.row_update import row_updated


class _LU:
    """A sparse LU with a solve counter (the Factorised protocol)."""

    def __init__(self, matrix: sp.csc_matrix) -> None:
        self._lu = spl.splu(matrix)
        self.solves = 0

    @property
    def nbytes(self) -> int:
        return 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        self.solves += 1
        return np.asarray(self._lu.solve(b))


def _system(rng: np.random.Generator, n: int) -> sp.csc_matrix:
    a = sp.random(n, n, density=0.05, random_state=rng, format="csr")
    return (a + sp.diags(4.0 + rng.random(n))).tocsc()


def test_the_updated_solve_is_the_solve_with_the_rows_replaced() -> None:
    rng = np.random.default_rng(7)
    n = 120
    m = _system(rng, n)
    rows = np.array([3, 50, 51, 119])
    new_rows = sp.random(rows.size, n, density=0.1, random_state=rng, format="csr") + sp.csr_matrix(
        (np.full(rows.size, 5.0), (np.arange(rows.size), rows)), shape=(rows.size, n)
    )
    delta = (new_rows - m.tocsr()[rows]).tocsr()
    base = _LU(m)
    solver = row_updated(base, rows, delta, {})
    assert solver is not None and solver.rank == rows.size
    replaced = m.tolil()
    for a, r in enumerate(rows):
        replaced[r] = new_rows[a]
    b = rng.normal(size=n)
    exact = spl.spsolve(replaced.tocsc(), b)
    np.testing.assert_allclose(solver.solve(b), exact, rtol=1e-10, atol=1e-12 * np.abs(exact).max())
    # the base alone solves a different system: the update matters
    assert np.abs(base.solve(b) - exact).max() > 1e-3 * np.abs(exact).max()


def test_the_columns_of_a_factorisation_are_solved_once() -> None:
    rng = np.random.default_rng(8)
    n = 60
    m = _system(rng, n)
    base = _LU(m)
    cache: dict[int, np.ndarray] = {}
    d1 = sp.random(2, n, density=0.2, random_state=rng, format="csr")
    assert row_updated(base, np.array([4, 9]), d1, cache) is not None
    assert base.solves == 2
    d2 = sp.random(3, n, density=0.2, random_state=rng, format="csr")
    assert row_updated(base, np.array([9, 4, 30]), d2, cache) is not None
    assert base.solves == 3  # only node 30 is new


def test_a_singular_update_is_refused() -> None:
    rng = np.random.default_rng(9)
    n = 40
    m = _system(rng, n)
    rows = np.array([5, 6])
    delta = (-m.tocsr()[rows]).tocsr()  # the two rows become zero
    assert row_updated(_LU(m), rows, delta, {}) is None


class _ManyLU(_LU):
    """As _LU, with the Factorised protocol's optional solve_many (counted apart)."""

    def __init__(self, matrix: sp.csc_matrix) -> None:
        super().__init__(matrix)
        self.batches: list[int] = []

    def solve_many(self, b: np.ndarray) -> np.ndarray:
        self.batches.append(b.shape[1])
        return np.asarray(self._lu.solve(b))


def test_the_new_columns_are_solved_in_one_batch_where_the_factorisation_can() -> None:
    rng = np.random.default_rng(10)
    n = 80
    m = _system(rng, n)
    rows = np.array([2, 11, 40, 41])
    delta = sp.random(rows.size, n, density=0.1, random_state=rng, format="csr")
    batched, single = _ManyLU(m), _LU(m)
    cache_b: dict[int, np.ndarray] = {5: np.asarray(batched._lu.solve(np.eye(n)[5]))}
    cache_s: dict[int, np.ndarray] = dict(cache_b)
    rows_b = np.concatenate([rows, [5]])
    delta_b = sp.vstack([delta, sp.random(1, n, density=0.1, random_state=rng, format="csr")]).tocsr()
    got = row_updated(batched, rows_b, delta_b, cache_b)
    want = row_updated(single, rows_b, delta_b, cache_s)
    assert got is not None and want is not None
    assert batched.batches == [4] and batched.solves == 0  # node 5's column was kept
    assert single.solves == 4
    assert sorted(cache_b) == sorted(cache_s) == sorted(rows_b.tolist())
    for i in rows_b.tolist():
        np.testing.assert_allclose(cache_b[i], cache_s[i], rtol=1e-12, atol=1e-14)
    b = rng.normal(size=n)
    np.testing.assert_allclose(got.solve(b), want.solve(b), rtol=1e-10, atol=1e-12)


def test_the_capacitance_factors_are_lu_factors_and_near_singular_ones_are_refused() -> None:
    import scipy.linalg as sla

    from hipwear.row_update import MAX_CAPACITANCE_CONDITION, _capacitance_factors

    rng = np.random.default_rng(11)
    cap = np.eye(40) + 0.1 * rng.normal(size=(40, 40))
    lu, piv = sla.lu_factor(cap, check_finite=False)
    got = _capacitance_factors(cap.copy())
    assert got is not None
    assert np.array_equal(got[0], lu) and np.array_equal(got[1], piv)  # the same LAPACK call
    # a 3x3 diagonal with condition 1e13 (above the bound) is refused, one with 1e8 is not
    assert MAX_CAPACITANCE_CONDITION == 1e10
    assert _capacitance_factors(np.diag([1.0, 1.0, 1e-13])) is None
    assert _capacitance_factors(np.diag([1.0, 1.0, 1e-8])) is not None
    assert _capacitance_factors(np.diag([1.0, np.nan, 1.0])) is None
    assert _capacitance_factors(np.diag([1.0, 0.0, 1.0])) is None
