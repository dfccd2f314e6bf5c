"""One Arnoldi step of GMRES (:func:`hipwear.krylov.gmres`) in compiled code.

Modified Gram-Schmidt of the new vector against the basis, then the Givens rotations of the
Hessenberg column (Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., algorithms 6.2
and 6.9 with 9.6): the NumPy loop it replaces made two NumPy calls per basis vector and one per
rotation (about 20 per iteration at two or three iterations per GMRES call).

Legend: ``w`` the new vector (overwritten by its orthogonal part), ``basis`` (restart + 1, n) with
rows 0..j filled, ``hess`` (restart + 1, restart) the rotated Hessenberg matrix, ``cs, sn`` the
rotations, ``g`` the rotated right-hand side.
"""

from __future__ import annotations

import math

from .._jit import jit


@jit
def arnoldi_step(w, basis, hess, cs, sn, g, j):
    """Orthogonalise ``w`` against basis rows 0..j, rotate column j; return (h_next, denom).

    ``h_next`` is the norm of the orthogonal part of ``w``.  ``denom`` (the new diagonal entry
    after the rotation) 0 means the operator maps the vector to 0 (a singular operator): then
    nothing else is changed beyond column j's projections.  Otherwise ``cs[j], sn[j]``,
    ``hess[j, j]`` and ``g[j], g[j + 1]`` are updated.
    """
    n = w.size
    for i in range(j + 1):
        h = 0.0
        for q in range(n):
            h += w[q] * basis[i, q]
        hess[i, j] = h
        for q in range(n):
            w[q] -= h * basis[i, q]
    s = 0.0
    for q in range(n):
        s += w[q] * w[q]
    h_next = math.sqrt(s)
    for i in range(j):  # earlier rotations on the new column
        a = hess[i, j]
        c = hess[i + 1, j]
        hess[i, j] = cs[i] * a + sn[i] * c
        hess[i + 1, j] = -sn[i] * a + cs[i] * c
    denom = math.hypot(hess[j, j], h_next)
    if denom == 0.0:
        return h_next, denom
    cs[j] = hess[j, j] / denom
    sn[j] = h_next / denom
    hess[j, j] = denom
    g[j + 1] = -sn[j] * g[j]
    g[j] *= cs[j]
    return h_next, denom
