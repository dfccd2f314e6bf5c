"""hipwear._lapack.lu_solve: the same ?getrs call as scipy.linalg.lu_solve, without its wrapper."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from hipwear._lapack import lu_solve


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("trans", [0, 1])
@pytest.mark.parametrize("columns", [None, 5])
def test_lu_solve_is_scipys_to_the_bit(dtype: type, trans: int, columns: int | None) -> None:
    rng = np.random.default_rng(3)
    a = (rng.standard_normal((40, 40)) + 40 * np.eye(40)).astype(dtype)
    factors = sla.lu_factor(a)
    b = rng.standard_normal(40 if columns is None else (40, columns)).astype(dtype)
    x = lu_solve(factors, b, trans=trans)
    assert x.dtype == dtype and x.shape == b.shape
    assert np.array_equal(x, sla.lu_solve(factors, b, trans=trans, check_finite=False))
    atol = 1e-4 if dtype == np.float32 else 1e-12
    np.testing.assert_allclose((a.T if trans else a) @ x, b, rtol=0, atol=atol)


def test_lu_solve_checks_the_shape_and_takes_empty_right_hand_sides() -> None:
    factors = sla.lu_factor(np.eye(3))
    with pytest.raises(ValueError, match="incompatible"):
        lu_solve(factors, np.ones(4))
    assert lu_solve(factors, np.ones((3, 0))).shape == (3, 0)
    b = np.ones(3)
    lu_solve(factors, b)
    assert np.array_equal(b, np.ones(3))  # not overwritten
