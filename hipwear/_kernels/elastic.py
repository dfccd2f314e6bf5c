"""Dense blocks of the elastic influence matrix (model.md 6.1), and the deformation of a few point loads.

Legend: ``infl`` the (2n - 1, 2n - 1) cell kernel (any units; deformation at offset (i', j') per
unit pressure, ``infl[i' + n - 1, j' + n - 1]``), ``rows`` / ``cols`` flat node indices
``i * n + j`` of an n x n grid.  The block is the dense matrix D[rows, cols] of the convolution
delta_r = sum_c D_{r - c} p_c, without the integer offset arrays fancy indexing would build.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit


@jit
def gather_influence(infl, n, rows, cols, out):
    """Write out[a, b] = infl[i_a - i_b + n - 1, j_a - j_b + n - 1], rows[a] = i_a n + j_a (cols alike).

    Each column's offset into the flattened kernel is computed once, so the inner loop is one
    indexed load per entry (it vectorises as a gather): 0.26 against 2.74 ms for a 2083 x 256
    float32 block at 129 nodes, where two integer divisions per entry dominated (session 39).
    """
    w = 2 * n - 1
    flat = infl.ravel()
    offset = np.empty(cols.size, dtype=np.int64)
    for b in range(cols.size):
        ib = cols[b] // n
        offset[b] = ib * w + (cols[b] - ib * n)
    for a in range(rows.size):
        ia = rows[a] // n
        base = (ia + n - 1) * w + (rows[a] - ia * n) + n - 1
        dst = out[a]
        for b in range(cols.size):
            dst[b] = flat[base - offset[b]]


@jit
def add_point_deformations(infl, n, nodes, values, out):
    """Add to ``out`` (n, n) the deformation of the loads ``values`` at the flat nodes ``nodes``.

    out[i, j] += sum_a values[a] infl[i - i_a + n - 1, j - j_a + n - 1]: the convolution of a
    pressure field that is zero but at a few nodes, directly (n^2 multiply-adds per node, against
    an FFT for the whole field).
    """
    for a in range(nodes.size):
        ia = nodes[a] // n
        ja = nodes[a] - ia * n
        c = values[a]
        first = n - 1 - ja
        for i in range(n):
            # row slices: no index wrap-around test per entry, so the loop vectorises (2.4 against
            # 14 us per loaded node at 65 nodes, the same sums)
            src = infl[i - ia + n - 1, first : first + n]
            dst = out[i]
            for j in range(n):
                dst[j] += c * src[j]
