"""Compressed-row assembly of the Newton system's local part (:meth:`hipwear.newton.NewtonSolver.linearise`).

The semismooth Newton system (model.md 11; :mod:`hipwear.ehl`) has, in reduced numbering
(interior nodes 0..m-1, then the eccentricity X at m..m+2), one row per interior node by its kind
and three load rows:

* a fluid node: dr/dP of the Reynolds row (the 5-point stencil, boundary columns dropped) and
  dr/dX (3 columns);
* a cavitated node: 1 on the diagonal (P = 0);
* a floor node: D00 on the diagonal and -r_hat (3 columns: H - H0 = 0);
* a load row: the force of each interior node's pressure (m columns, every one kept).

:func:`local_jacobian_csr` writes that matrix straight into compressed rows with ascending columns,
no entry repeated and explicit zeros kept: the arrays scipy's coordinate-to-CSR conversion gives for
the same triplets, without its sorting (65 nodes, 50 linearisations of a wear run replayed: the
assembly 0.16-0.18 ms against 0.47-0.51 ms through scipy's coordinate format).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit, jit_exact


@jit
def local_jacobian_csr(
    m, fluid_pos, rows_red, cols_red, vals, drdx, cav_pos, floor_pos, d00, floor_shape, lr
):
    """Return (indptr, indices, data) of the (m + 3) x (m + 3) local Jacobian (module docstring).

    ``rows_red, cols_red, vals``: the dr/dP triplets of the fluid rows in reduced numbering, grouped
    by row (rows ascending, any column order within a row); ``drdx`` (n_fluid, 3): dr/dX of the
    fluid rows ``fluid_pos``; ``floor_shape`` (n_floor, 3): r_hat at the floor rows ``floor_pos``;
    ``lr`` (3, m): the load rows.  Column indices are int32, as scipy stores them at these sizes.
    """
    size = m + 3
    indptr = np.zeros(size + 1, dtype=np.int64)
    for q in range(rows_red.size):
        indptr[rows_red[q] + 1] += 1
    for a in range(fluid_pos.size):
        indptr[fluid_pos[a] + 1] += 3
    for a in range(cav_pos.size):
        indptr[cav_pos[a] + 1] += 1
    for a in range(floor_pos.size):
        indptr[floor_pos[a] + 1] += 4
    for d in range(3):
        indptr[m + d + 1] += m
    for r in range(size):
        indptr[r + 1] += indptr[r]
    nnz = indptr[size]
    indices = np.empty(nnz, dtype=np.int32)
    data = np.empty(nnz)
    fill = indptr[:size].copy()
    for q in range(rows_red.size):
        # insertion into the row's entries written so far (at most 5: the stencil)
        r = rows_red[q]
        c = cols_red[q]
        pos = fill[r]
        while pos > indptr[r] and indices[pos - 1] > c:
            indices[pos] = indices[pos - 1]
            data[pos] = data[pos - 1]
            pos -= 1
        indices[pos] = c
        data[pos] = vals[q]
        fill[r] += 1
    for a in range(fluid_pos.size):  # the X columns come after every node column
        r = fluid_pos[a]
        k = fill[r]
        for d in range(3):
            indices[k + d] = m + d
            data[k + d] = drdx[a, d]
        fill[r] = k + 3
    for a in range(cav_pos.size):
        r = cav_pos[a]
        indices[fill[r]] = r
        data[fill[r]] = 1.0
    for a in range(floor_pos.size):
        r = floor_pos[a]
        k = fill[r]
        indices[k] = r
        data[k] = d00
        for d in range(3):
            indices[k + 1 + d] = m + d
            data[k + 1 + d] = -floor_shape[a, d]
    for d in range(3):
        k = indptr[m + d]
        for c in range(m):
            indices[k + c] = c
            data[k + c] = lr[d, c]
    return indptr, indices, data


@jit_exact
def jacobian_product(
    v, dh, rows, cols, vals, dh_ptr, dh_idx, dh_val, fluid_pos, cav_pos, floor_pos, floor_node, out
):
    """Write the node rows of J v (unscaled) into ``out[:m]`` (``NewtonSolver._apply_jacobian``).

    ``v`` the reduced vector (interior nodes, then X); ``dh`` (n*n,) the film change of v, the
    FFT deformation of its pressure part less r_hat . dX; ``rows, cols, vals`` the local dr/dP
    triplets in reduced numbering, accumulated in their order (as ``np.add.at``); ``dh_ptr,
    dh_idx, dh_val`` dr/dH of the fluid rows (compressed rows over grid nodes, summed per row as
    scipy's CSR product does, then added); cavitated rows copy v, floor rows the film change at
    their grid node ``floor_node``.  Without fastmath: the same bits as the NumPy expression.
    """
    m = out.size - 3
    for q in range(m):
        out[q] = 0.0
    for e in range(rows.size):
        out[rows[e]] += vals[e] * v[cols[e]]
    for a in range(fluid_pos.size):
        s = 0.0
        for p in range(dh_ptr[a], dh_ptr[a + 1]):
            s += dh_val[p] * dh[dh_idx[p]]
        out[fluid_pos[a]] += s
    for a in range(cav_pos.size):
        out[cav_pos[a]] = v[cav_pos[a]]
    for a in range(floor_pos.size):
        out[floor_pos[a]] = dh[floor_node[a]]


@jit_exact
def eccentricity_columns(dh_ptr, dh_idx, dh_val, rigid_shape, out):
    """Write dr/dX = -(dr/dH) r_hat of the fluid rows into ``out`` (n_rows, 3) (``NewtonSolver.linearise``).

    ``dh_ptr, dh_idx, dh_val``: dr/dH in compressed rows over the grid nodes; ``rigid_shape``
    (n*n, 3): r_hat of each node (the film's change per unit X is -r_hat).  Each row summed in
    its entries' order from zero, as scipy's CSR times dense product (``csr_matvecs``) sums it,
    then negated: without fastmath, the bits of ``-(d_h @ rigid_shape)`` (0.07-0.12 ms per call
    through scipy at 65 nodes, one per Newton direction).
    """
    for a in range(out.shape[0]):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for p in range(dh_ptr[a], dh_ptr[a + 1]):
            w = dh_val[p]
            c = dh_idx[p]
            s0 += w * rigid_shape[c, 0]
            s1 += w * rigid_shape[c, 1]
            s2 += w * rigid_shape[c, 2]
        out[a, 0] = -s0
        out[a, 1] = -s1
        out[a, 2] = -s2
