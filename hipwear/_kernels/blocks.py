"""Block split of the local Newton Jacobian for the Schur preconditioner (:mod:`hipwear.schur`).

The preconditioner partitions the reduced unknowns (interior nodes, then the eccentricity X) into
three groups: ``f`` (0, the sparse far field), ``z`` (1, the window's fluid and floor nodes and X)
and ``c`` (2, the cavitated nodes, identity rows).  It needs six blocks of the local Jacobian: ff
(the far-field matrix, factorised), fz (its couplings into the window), fc, zf, zz and zc.

Legend: ``indptr, indices, data`` the Jacobian in canonical compressed rows (ascending columns,
no repeats); ``group[i]`` the group of reduced index i (-1: none), ``pos[i]`` its position within
its group; ``n_f, n_z`` the group sizes.  Each group's indices must be ascending, so that its rows
arrive in position order and a block's compressed rows are written in one pass.

:func:`split_blocks` writes the blocks in one pass over the entries (session 19: 0.9 ms for the
scattered NumPy passes of the split plus 1.5 ms for three CSR constructions and 1.4 ms for the
coupling columns per build at 65 nodes, this machine, against one kernel call);
:func:`upper_csc` writes the far-field matrix, permuted and row-scaled, as the upper triangle in
compressed columns for the Cholesky factorisation (:class:`hipwear.cholesky.ScaledSymmetricSolver`),
in the order a stable sort by column gives.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit, jit_inline


@jit
def split_blocks(indptr, indices, data, group, pos, n_f, n_z):
    """Return the six blocks (module docstring), in positions within the groups.

    Returns
    -------
    ff, fz, zz : (rows, cols, values)
        Coordinate triplets in the Jacobian's entry order (row-major, ascending columns).
    fc, zf, zc : (indptr, indices, values)
        Compressed rows of shapes (n_f, n_c), (n_z, n_f), (n_z, n_c).
    """
    size = indptr.size - 1
    cnt = np.zeros((2, 3), dtype=np.int64)
    for r in range(size):
        gr = group[r]
        if gr != 0 and gr != 1:
            continue
        for p in range(indptr[r], indptr[r + 1]):
            gc = group[indices[p]]
            if gc >= 0:
                cnt[gr, gc] += 1
    ff_r = np.empty(cnt[0, 0], dtype=np.int64)
    ff_c = np.empty(cnt[0, 0], dtype=np.int64)
    ff_v = np.empty(cnt[0, 0])
    fz_r = np.empty(cnt[0, 1], dtype=np.int64)
    fz_c = np.empty(cnt[0, 1], dtype=np.int64)
    fz_v = np.empty(cnt[0, 1])
    fc_p = np.zeros(n_f + 1, dtype=np.int64)
    fc_i = np.empty(cnt[0, 2], dtype=np.int64)
    fc_v = np.empty(cnt[0, 2])
    zf_p = np.zeros(n_z + 1, dtype=np.int64)
    zf_i = np.empty(cnt[1, 0], dtype=np.int64)
    zf_v = np.empty(cnt[1, 0])
    zz_r = np.empty(cnt[1, 1], dtype=np.int64)
    zz_c = np.empty(cnt[1, 1], dtype=np.int64)
    zz_v = np.empty(cnt[1, 1])
    zc_p = np.zeros(n_z + 1, dtype=np.int64)
    zc_i = np.empty(cnt[1, 2], dtype=np.int64)
    zc_v = np.empty(cnt[1, 2])
    k00 = 0
    k01 = 0
    k02 = 0
    k10 = 0
    k11 = 0
    k12 = 0
    for r in range(size):
        gr = group[r]
        if gr != 0 and gr != 1:
            continue
        pr = pos[r]
        for p in range(indptr[r], indptr[r + 1]):
            col = indices[p]
            gc = group[col]
            if gc < 0:
                continue
            pc = pos[col]
            v = data[p]
            if gr == 0:
                if gc == 0:
                    ff_r[k00] = pr
                    ff_c[k00] = pc
                    ff_v[k00] = v
                    k00 += 1
                elif gc == 1:
                    fz_r[k01] = pr
                    fz_c[k01] = pc
                    fz_v[k01] = v
                    k01 += 1
                else:
                    fc_i[k02] = pc
                    fc_v[k02] = v
                    k02 += 1
            elif gc == 0:
                zf_i[k10] = pc
                zf_v[k10] = v
                k10 += 1
            elif gc == 1:
                zz_r[k11] = pr
                zz_c[k11] = pc
                zz_v[k11] = v
                k11 += 1
            else:
                zc_i[k12] = pc
                zc_v[k12] = v
                k12 += 1
        if gr == 0:
            fc_p[pr + 1] = k02
        else:
            zf_p[pr + 1] = k10
            zc_p[pr + 1] = k12
    return (
        (ff_r, ff_c, ff_v),
        (fz_r, fz_c, fz_v),
        (zz_r, zz_c, zz_v),
        (fc_p, fc_i, fc_v),
        (zf_p, zf_i, zf_v),
        (zc_p, zc_i, zc_v),
    )


@jit
def upper_csc(row, col, val, scale, inv):
    """Return (indptr, indices, data): C = -A / s of the triplets (row, col, val) of A, permuted.

    Entry e lands in column ``inv[col[e]]`` at row ``inv[row[e]]`` with value
    ``-val[e] / scale[row[e]]`` if that row is not below the column (the upper triangle of the
    symmetric C); within a column the entries keep their triplet order (a stable sort by column).
    """
    n = scale.size
    counts = np.zeros(n, dtype=np.int64)
    for e in range(row.size):
        pc = inv[col[e]]
        if inv[row[e]] <= pc:
            counts[pc] += 1
    indptr = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        indptr[j + 1] = indptr[j] + counts[j]
    nxt = indptr[:-1].copy()
    indices = np.empty(indptr[n], dtype=np.int64)
    data = np.empty(indptr[n])
    for e in range(row.size):
        pr = inv[row[e]]
        pc = inv[col[e]]
        if pr <= pc:
            q = nxt[pc]
            nxt[pc] += 1
            indices[q] = pr
            data[q] = -val[e] / scale[row[e]]
    return indptr, indices, data


@jit
def compact_rows(indptr, indices, data, rows, n_cols):
    """Return (cols, ptr, idx, val): rows ``rows`` of a compressed-row matrix on its used columns only.

    ``cols`` the ascending distinct columns those rows use (of ``n_cols``); ``ptr, idx, val`` the
    rows in compressed form with columns renumbered as positions in ``cols``, every row's entries
    in their original order: what scipy's ``A[rows][:, cols]`` gives (the dense elastic block's
    dr/dH of the window rows, :meth:`hipwear.preconditioners.PreconditionerBuilder.dense_window`),
    without its two fancy-indexing passes.
    """
    used = np.zeros(n_cols, dtype=np.bool_)
    total = 0
    for a in range(rows.size):
        r = rows[a]
        total += indptr[r + 1] - indptr[r]
        for p in range(indptr[r], indptr[r + 1]):
            used[indices[p]] = True
    position = np.empty(n_cols, dtype=np.int64)
    count = 0
    for j in range(n_cols):
        if used[j]:
            position[j] = count
            count += 1
    cols = np.empty(count, dtype=np.int64)
    for j in range(n_cols):
        if used[j]:
            cols[position[j]] = j
    ptr = np.empty(rows.size + 1, dtype=np.int64)
    idx = np.empty(total, dtype=np.int64)
    val = np.empty(total, dtype=data.dtype)
    ptr[0] = 0
    k = 0
    for a in range(rows.size):
        r = rows[a]
        for p in range(indptr[r], indptr[r + 1]):
            idx[k] = position[indices[p]]
            val[k] = data[p]
            k += 1
        ptr[a + 1] = k
    return cols, ptr, idx, val


@jit_inline
def _touch(c, a, mark, value, touched, count):
    """Start column ``c`` of row ``a`` at 0 the first time the row meets it; return the new count."""
    if mark[c] != a:
        mark[c] = a
        value[c] = 0.0
        touched[count] = c
        return count + 1
    return count


@jit
def row_delta(
    new_indptr,
    new_indices,
    new_data,
    old_indptr,
    old_indices,
    old_data,
    rows,
    in_window,
    keep,
    elastic,
    win_cols,
):
    """Return (indptr, indices, data): the change of rows ``rows`` of the dense-window preconditioner.

    The rows ``rows`` (reduced indices) of the new local Jacobian minus the old one (both in
    compressed rows over the same columns); a row outside the window (``in_window`` False) keeps
    only the columns ``keep`` allows (its border couplings to the window's non-cavitated nodes
    are not in the preconditioner); a window row gets the next row of ``elastic`` (its elastic
    row's change over the window columns ``win_cols``, in window order) added.  The result is in
    canonical compressed rows (ascending columns, no repeats, no zeros): what scipy's sparse
    sum of those parts gives (:meth:`hipwear.preconditioners.PreconditionerBuilder.row_updated`),
    without its dozen matrix constructions per row update.
    """
    n_cols = keep.size
    k = rows.size
    bound = 0
    for a in range(k):
        r = rows[a]
        bound += new_indptr[r + 1] - new_indptr[r] + old_indptr[r + 1] - old_indptr[r]
        if in_window[a]:
            bound += win_cols.size
    value = np.zeros(n_cols)
    mark = np.full(n_cols, -1, dtype=np.int64)
    touched = np.empty(n_cols, dtype=np.int64)
    indptr = np.zeros(k + 1, dtype=np.int64)
    indices = np.empty(bound, dtype=np.int64)
    data = np.empty(bound)
    q = 0
    e = 0  # the next elastic row
    for a in range(k):
        r = rows[a]
        count = 0
        for p in range(new_indptr[r], new_indptr[r + 1]):
            c = new_indices[p]
            count = _touch(c, a, mark, value, touched, count)
            value[c] += new_data[p]
        for p in range(old_indptr[r], old_indptr[r + 1]):
            c = old_indices[p]
            count = _touch(c, a, mark, value, touched, count)
            value[c] -= old_data[p]
        window_row = in_window[a]
        if window_row:
            for j in range(win_cols.size):
                c = win_cols[j]
                count = _touch(c, a, mark, value, touched, count)
                value[c] += elastic[e, j]
            e += 1
        cols = np.sort(touched[:count])
        for t in range(count):
            c = cols[t]
            v = value[c]
            if v != 0.0 and (window_row or keep[c]):
                indices[q] = c
                data[q] = v
                q += 1
        indptr[a + 1] = q
    return indptr, indices[:q], data[:q]
