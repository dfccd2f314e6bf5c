"""Gather of dense blocks of the elastic influence matrix (model.md 6.1), for the preconditioner.

Legend: ``infl`` the (2n - 1, 2n - 1) cell kernel (any units; deformation at offset (i', j') per
unit pressure, ``infl[i' + n - 1, j' + n - 1]``), ``rows`` / ``cols`` flat node indices
``i * n + j`` of an n x n grid.  The block is the dense matrix D[rows, cols] of the convolution
delta_r = sum_c D_{r - c} p_c, without the integer offset arrays fancy indexing would build.
"""

from __future__ import annotations

from .._jit import jit


@jit
def gather_influence(infl, n, rows, cols, out):
    """Write out[a, b] = infl[i_a - i_b + n - 1, j_a - j_b + n - 1], rows[a] = i_a n + j_a (cols alike)."""
    for a in range(rows.size):
        ia = rows[a] // n
        ja = rows[a] - ia * n
        for b in range(cols.size):
            ib = cols[b] // n
            jb = cols[b] - ib * n
            out[a, b] = infl[ia - ib + n - 1, ja - jb + n - 1]
