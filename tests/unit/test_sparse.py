"""hipwear._sparse.csr: the matrix scipy builds from the same parts, with int32 indices."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from hipwear._sparse import csr


def test_csr_from_int64_parts_equals_scipys_matrix() -> None:
    rng = np.random.default_rng(0)
    rows, cols = 40, 300
    counts = rng.integers(0, 9, rows)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    indices = rng.integers(0, cols, int(indptr[-1])).astype(np.int64)
    data = rng.standard_normal(indices.size)
    ours = csr(data, indices, indptr, (rows, cols))
    theirs = sp.csr_matrix((data, indices, indptr), shape=(rows, cols))
    assert ours.indices.dtype == np.int32 and ours.indptr.dtype == np.int32
    assert ours.indices.dtype == theirs.indices.dtype  # scipy's own choice at this size
    np.testing.assert_array_equal(ours.indices, theirs.indices)
    np.testing.assert_array_equal(ours.indptr, theirs.indptr)
    assert np.shares_memory(ours.data, data)  # not copied
    x = rng.standard_normal(cols)
    np.testing.assert_array_equal(ours @ x, theirs @ x)
