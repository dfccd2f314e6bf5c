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
from .cholesky import solve_in_place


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
