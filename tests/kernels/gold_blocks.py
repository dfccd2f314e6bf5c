"""Plain NumPy twins of :mod:`hipwear._kernels.blocks` (the Schur preconditioner's block split).

The split as it was done before the kernel (session 18): each entry of the canonical CSR matrix
gets the groups of its row and column; a block is the entries of one group pair, in entry order;
compressed rows by a bincount of the row positions.  The upper-triangle CSC by a stable argsort.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def split_blocks_gold(jac: sp.csr_matrix, f: np.ndarray, z: np.ndarray, c: np.ndarray) -> dict:
    """Return the blocks ff, fz, zz (triplets) and fc, zf, zc (indptr, indices, values)."""
    jac = sp.csr_matrix(jac)
    jac.sum_duplicates()
    size = jac.shape[0]
    group = np.full(size, -1)
    pos = np.zeros(size, dtype=np.int64)
    for g, idx in enumerate((f, z, c)):
        group[idx] = g
        pos[idx] = np.arange(idx.size)
    row = np.repeat(np.arange(size), np.diff(jac.indptr))
    col = jac.indices
    gr, gc = group[row], group[col]
    sizes = (f.size, z.size, c.size)

    def triplets(a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.flatnonzero((gr == a) & (gc == b))
        return pos[row[k]], pos[col[k]], jac.data[k]

    def compressed(a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, cc, v = triplets(a, b)
        indptr = np.zeros(sizes[a] + 1, dtype=np.int64)
        np.cumsum(np.bincount(r, minlength=sizes[a]), out=indptr[1:])
        return indptr, cc, v

    return {
        "ff": triplets(0, 0),
        "fz": triplets(0, 1),
        "zz": triplets(1, 1),
        "fc": compressed(0, 2),
        "zf": compressed(1, 0),
        "zc": compressed(1, 2),
    }


def upper_csc_gold(
    row: np.ndarray, col: np.ndarray, val: np.ndarray, scale: np.ndarray, inv: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the upper triangle of -A / s, permuted by ``inv``, in compressed columns."""
    n = scale.size
    pr, pc = inv[row], inv[col]
    upper = pr <= pc
    by_col = np.argsort(pc[upper], kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(pc[upper], minlength=n), out=indptr[1:])
    data = -val[upper] / scale[row[upper]]
    return indptr, pr[upper][by_col], data[by_col]
