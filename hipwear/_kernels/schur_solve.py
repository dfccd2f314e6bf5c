"""The far-field half of a Schur-preconditioner solve (:meth:`hipwear.schur.SchurPreconditioner.solve`).

With the cavitated unknowns ``c`` (identity rows), the far field ``f`` (sparse Cholesky of
-A_ff / s, :class:`hipwear.cholesky.ScaledSymmetricSolver`) and the window ``z`` (dense LU), a solve
is

    x_c = b_c,   y_f = A_ff^-1 (b_f - A_fc x_c),   rhs_z = b_z - A_zc x_c - A_zf y_f,

then the window's LU and the back-substitution into the far field.  :func:`far_field_solve`
does the first part in one call: the gathers, the three compressed-row products, the row scaling
and permutation of the Cholesky solve and the solve itself, which were about 15 NumPy and scipy
calls (0.4 of a 0.83 ms solve at 65 nodes).  Compiled without fastmath, each step in the order
NumPy and scipy's compressed-row product take it: the same bits.

Legend: ``*_ptr, *_idx, *_val`` a block in compressed rows (columns are positions in the group of
the block's second letter); ``scale`` the far field's row scale s, ``perm`` its elimination order
(position q holds far-field node perm[q]); ``lp, li, lx`` the Cholesky factor L.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit_exact
from .cholesky import solve_in_place, solve_rows_in_place


@jit_exact
def far_field_solve(
    b, c, f, z, fc_ptr, fc_idx, fc_val, scale, perm, lp, li, lx,
    zc_ptr, zc_idx, zc_val, zf_ptr, zf_idx, zf_val, yf, rhs,
):  # fmt: skip
    """Write y_f into ``yf`` (f.size) and b_z - A_zc x_c - A_zf y_f into ``rhs`` (z.size)."""
    nf = f.size
    work = np.empty((nf, 1))
    for r in range(nf):
        s = 0.0
        for p in range(fc_ptr[r], fc_ptr[r + 1]):
            s += fc_val[p] * b[c[fc_idx[p]]]
        yf[r] = b[f[r]] - s  # b_f - A_fc x_c
    for q in range(nf):
        node = perm[q]
        work[q, 0] = -yf[node] / scale[node]  # C y = -(b_f - A_fc x_c) / s, in elimination order
    if nf:
        solve_in_place(lp, li, lx, work)
    for q in range(nf):
        yf[perm[q]] = work[q, 0]
    for r in range(z.size):
        s = 0.0
        for p in range(zc_ptr[r], zc_ptr[r + 1]):
            s += zc_val[p] * b[c[zc_idx[p]]]
        t = 0.0
        for p in range(zf_ptr[r], zf_ptr[r + 1]):
            t += zf_val[p] * yf[zf_idx[p]]
        rhs[r] = (b[z[r]] - s) - t


@jit_exact
def _accumulate_row(ptr, idx, val, r, cols, src, acc):
    """acc[q] += sum over row r of the compressed rows (ptr, idx, val) of val * src[cols[idx], q]."""
    for p in range(ptr[r], ptr[r + 1]):
        v = val[p]
        row = cols[idx[p]]
        for q in range(acc.size):
            acc[q] += v * src[row, q]


@jit_exact
def far_field_solve_many(
    b, c, f, z, fc_ptr, fc_idx, fc_val, scale, perm, lp, li, lx,
    zc_ptr, zc_idx, zc_val, zf_ptr, zf_idx, zf_val, yf, rhs,
):  # fmt: skip
    """As :func:`far_field_solve` for the columns of ``b`` (N, k): ``yf`` (f.size, k), ``rhs`` (z.size, k).

    Each column sees the operations of :func:`far_field_solve` in its order, the columns
    innermost (the far field's factor and blocks read once for all of them); the Cholesky solve
    is :func:`~hipwear._kernels.cholesky.solve_rows_in_place`.
    """
    nf = f.size
    k = b.shape[1]
    acc = np.empty(k)
    acc2 = np.empty(k)
    for r in range(nf):
        acc[:] = 0.0
        _accumulate_row(fc_ptr, fc_idx, fc_val, r, c, b, acc)
        for q in range(k):
            yf[r, q] = b[f[r], q] - acc[q]  # b_f - A_fc x_c
    work = np.empty((nf, k))
    for g in range(nf):
        node = perm[g]
        for q in range(k):
            work[g, q] = -yf[node, q] / scale[node]
    if nf:
        solve_rows_in_place(lp, li, lx, work)
    for g in range(nf):
        for q in range(k):
            yf[perm[g], q] = work[g, q]
    same = np.arange(nf)
    for r in range(z.size):
        acc[:] = 0.0
        acc2[:] = 0.0
        _accumulate_row(zc_ptr, zc_idx, zc_val, r, c, b, acc)
        _accumulate_row(zf_ptr, zf_idx, zf_val, r, same, yf, acc2)
        for q in range(k):
            rhs[r, q] = (b[z[r], q] - acc[q]) - acc2[q]
