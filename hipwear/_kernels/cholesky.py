"""Sparse Cholesky factorisation C = L L^T of a symmetric positive definite matrix (up-looking).

The algorithms of CSparse (T. A. Davis, *Direct Methods for Sparse Linear Systems*, SIAM 2006):
the elimination tree (``cs_etree``, section 4.1), the row patterns of L by reaches in that tree
(``cs_ereach``, 4.2), the up-looking numerical factorisation (``cs_chol``, 4.2) and the
triangular solves (``cs_lsolve`` / ``cs_ltsolve``, 3.1).  No ordering is chosen here: the caller
permutes C first (:mod:`hipwear.cholesky`).

Legend: ``n`` order of C; ``cp, ci, cx`` C in compressed-column form (both triangles or only the
upper one: entries below the diagonal are skipped); ``parent`` the elimination tree (-1 at a
root); ``lp, li, lx`` L in compressed-column form, the diagonal first in every column;
``stack, mark`` work arrays of length n.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit


@jit
def _ereach(cp, ci, k, parent, stack, mark):
    """Return top; stack[top:n] holds the pattern of row k of L (without k), topologically ordered."""
    n = parent.size
    top = n
    mark[k] = k
    for p in range(cp[k], cp[k + 1]):
        i = ci[p]
        if i > k:
            continue
        length = 0
        while mark[i] != k:
            stack[length] = i
            length += 1
            mark[i] = k
            i = parent[i]
        while length > 0:
            length -= 1
            top -= 1
            stack[top] = stack[length]
    return top


@jit
def symbolic(cp, ci, parent, counts):
    """Fill ``parent`` (elimination tree) and ``counts`` (nonzeros per column of L, diagonal included)."""
    n = parent.size
    ancestor = np.empty(n, dtype=np.int64)
    for k in range(n):
        parent[k] = -1
        ancestor[k] = -1
        for p in range(cp[k], cp[k + 1]):
            i = ci[p]
            while i != -1 and i < k:  # climb from i to its root, compressing the path to k
                nxt = ancestor[i]
                ancestor[i] = k
                if nxt == -1:
                    parent[i] = k
                i = nxt
    stack = np.empty(n, dtype=np.int64)
    mark = -np.ones(n, dtype=np.int64)
    for k in range(n):
        counts[k] = 1
    for k in range(n):
        top = _ereach(cp, ci, k, parent, stack, mark)
        for q in range(top, n):
            counts[stack[q]] += 1


@jit
def numeric(cp, ci, cx, parent, lp, li, lx):
    """Fill L (pattern from :func:`symbolic`'s counts as ``lp``); return False at a pivot <= 0."""
    n = parent.size
    nxt = np.empty(n, dtype=np.int64)
    for k in range(n):
        nxt[k] = lp[k]
    x = np.zeros(n)
    stack = np.empty(n, dtype=np.int64)
    mark = -np.ones(n, dtype=np.int64)
    for k in range(n):
        top = _ereach(cp, ci, k, parent, stack, mark)
        for p in range(cp[k], cp[k + 1]):
            if ci[p] <= k:
                x[ci[p]] += cx[p]
        d = x[k]
        x[k] = 0.0
        for q in range(top, n):
            i = stack[q]
            lki = x[i] / lx[lp[i]]
            x[i] = 0.0
            for p in range(lp[i] + 1, nxt[i]):
                x[li[p]] -= lx[p] * lki
            d -= lki * lki
            p = nxt[i]
            nxt[i] += 1
            li[p] = k
            lx[p] = lki
        if not d > 0.0:
            return False
        p = nxt[k]
        nxt[k] += 1
        li[p] = k
        lx[p] = math.sqrt(d)
    return True


@jit
def solve_in_place(lp, li, lx, b):
    """Overwrite each column of ``b`` (n, m) with C^-1 b: L y = b, then L^T x = y.

    The L^T solve is a dot product per column of L, summed in two interleaved partial sums: one
    running sum is a chain of dependent additions (the add latency per entry; measured, 1031
    nodes, 11107 nonzeros: 101 against 34 us for that half).
    """
    n = lp.size - 1
    for c in range(b.shape[1]):
        for j in range(n):
            v = b[j, c] / lx[lp[j]]
            b[j, c] = v
            for p in range(lp[j] + 1, lp[j + 1]):
                b[li[p], c] -= lx[p] * v
        for k in range(n):
            j = n - 1 - k
            p = lp[j] + 1
            end = lp[j + 1]
            s0 = 0.0
            s1 = 0.0
            while p + 1 < end:
                s0 += lx[p] * b[li[p], c]
                s1 += lx[p + 1] * b[li[p + 1], c]
                p += 2
            if p < end:
                s0 += lx[p] * b[li[p], c]
            b[j, c] = (b[j, c] - (s0 + s1)) / lx[lp[j]]


@jit
def solve_rows_in_place(lp, li, lx, b):
    """As :func:`solve_in_place` for many columns at once, the columns innermost.

    Each column sees the operations of :func:`solve_in_place` in its order (equal up to the
    rounding of fused multiply-adds, which the compiler may place differently in the vectorised
    loop); L is read once for all the columns instead of once per column (the batched solves
    M^-1 e_i of a row update, :meth:`hipwear.schur.SchurPreconditioner.solve_many`).
    """
    n = lp.size - 1
    m = b.shape[1]
    s0 = np.empty(m)
    s1 = np.empty(m)
    for j in range(n):
        d = lx[lp[j]]
        for c in range(m):
            b[j, c] = b[j, c] / d
        for p in range(lp[j] + 1, lp[j + 1]):
            i = li[p]
            lij = lx[p]
            for c in range(m):
                b[i, c] -= lij * b[j, c]
    for k in range(n):
        j = n - 1 - k
        p = lp[j] + 1
        end = lp[j + 1]
        for c in range(m):
            s0[c] = 0.0
            s1[c] = 0.0
        while p + 1 < end:
            i0 = li[p]
            i1 = li[p + 1]
            l0 = lx[p]
            l1 = lx[p + 1]
            for c in range(m):
                s0[c] += l0 * b[i0, c]
                s1[c] += l1 * b[i1, c]
            p += 2
        if p < end:
            i0 = li[p]
            l0 = lx[p]
            for c in range(m):
                s0[c] += l0 * b[i0, c]
        d = lx[lp[j]]
        for c in range(m):
            b[j, c] = (b[j, c] - (s0[c] + s1[c])) / d
