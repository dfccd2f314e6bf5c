"""A factorised preconditioner with some of its rows replaced, without refactorising (Woodbury).

The Newton solver of :mod:`hipwear.ehl` keeps a factorised preconditioner M while the iterate
moves; when a few nodes change kind (fluid, cavitated, floor), their rows of the Jacobian change
form while M keeps the old ones, and GMRES pays for each stale row.
With the rows of those nodes F replaced, the preconditioner is

    M' = M + E_F Delta ,   Delta = R_new - R_old  (|F| x N, sparse) ,

E_F the unit columns of F.  The Sherman-Morrison-Woodbury identity (Golub & Van Loan,
*Matrix Computations*, 4th ed., section 2.1.4) gives its inverse from M's:

    M'^-1 b = y - W (I + Delta W)^-1 Delta y ,   y = M^-1 b ,   W = M^-1 E_F ,

so a solve costs one solve with M, two thin products and an |F| x |F| solve, and the set-up
|F| solves with M (one per replaced row; the columns are kept for later corrections of the same
factorisation).  The capacitance matrix I + Delta W is factorised by LAPACK's ``?getrf`` (as
``scipy.linalg.lu_factor`` does) and its condition estimated from those factors by ``?gecon``
(1-norm), instead of ``numpy.linalg.cond``'s singular values: 0.13 against 0.76 ms for 100
replaced rows, 0.27 against 1.9 ms for 128 (session 41, this project's machine); a late 129-node
update makes about 95 row updates of 10-128 rows.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.sparse as sp
from scipy.linalg import get_lapack_funcs

from ._lapack import lu_solve
from .grid import FloatArray

__all__ = ["MAX_CAPACITANCE_CONDITION", "Factorised", "RowUpdatedSolver", "row_updated"]

# above this (1-norm) condition estimate of the capacitance matrix the updated matrix is taken as
# (nearly) singular
MAX_CAPACITANCE_CONDITION = 1e10


class Factorised(Protocol):
    """A factorised matrix M: ``solve(b)`` returns M^-1 b; ``nbytes`` is the memory it holds.

    One that also has ``solve_many(B)`` (M^-1 B for the columns of an (N, k) array, as
    :class:`hipwear.schur.SchurPreconditioner`) gets the new columns of a row update in one call.
    """

    @property
    def nbytes(self) -> int:
        """Memory held (bytes)."""
        ...

    def solve(self, b: FloatArray) -> FloatArray:
        """Return M^-1 b."""
        ...


class RowUpdatedSolver:
    """Solve with M + E_F Delta, given a solve with M (module docstring).

    Parameters
    ----------
    base : Factorised
        M (vectors of length N).
    columns : ndarray, shape (N, r)
        W = M^-1 E_F.
    delta : csr_matrix, shape (r, N)
        New rows minus old rows of the nodes F (in the order of ``columns``).
    capacitance : tuple
        ``scipy.linalg.lu_factor`` of I + Delta W.
    """

    def __init__(
        self,
        base: Factorised,
        columns: FloatArray,
        delta: sp.csr_matrix,
        capacitance: tuple[FloatArray, np.ndarray],
    ) -> None:
        self.base = base
        self._w = columns
        self._delta = delta
        self._lu = capacitance

    @property
    def nbytes(self) -> int:
        """Memory held, M's included (bytes)."""
        d = self._delta
        return int(
            self.base.nbytes
            + self._w.nbytes
            + self._lu[0].nbytes
            + d.data.nbytes
            + d.indices.nbytes
            + d.indptr.nbytes
        )

    @property
    def rank(self) -> int:
        """Number of replaced rows."""
        return int(self._w.shape[1])

    def solve(self, b: FloatArray) -> FloatArray:
        """Return (M + E_F Delta)^-1 b."""
        y = self.base.solve(b)
        t = lu_solve(self._lu, np.asarray(self._delta @ y))
        return np.asarray(y - self._w @ t)


def row_updated(
    base: Factorised,
    rows: np.ndarray,
    delta: sp.csr_matrix,
    column_cache: dict[int, FloatArray],
) -> RowUpdatedSolver | None:
    """Return the solver of M with the rows ``rows`` changed by ``delta``, or None if that is singular.

    Parameters
    ----------
    base : Factorised
        M (vectors of length N).
    rows : ndarray of int
        The replaced rows F (distinct indices below N).
    delta : csr_matrix, shape (rows.size, N)
        New minus old entries of those rows.
    column_cache : dict
        Columns M^-1 e_i already computed for this M (read and extended).

    Returns
    -------
    RowUpdatedSolver or None
        None when the capacitance matrix I + Delta W is singular or its 1-norm condition
        estimate exceeds ``MAX_CAPACITANCE_CONDITION`` (the caller then refactorises).
    """
    n = delta.shape[1]
    w = np.empty((n, rows.size))
    missing = [a for a, i in enumerate(rows.tolist()) if i not in column_cache]
    solve_many = getattr(base, "solve_many", None)
    if len(missing) > 1 and solve_many is not None:  # one pass over M's factors for all of them
        units = np.zeros((n, len(missing)))
        units[rows[missing], np.arange(len(missing))] = 1.0
        solved = np.asarray(solve_many(units), dtype=float)
        for q, a in enumerate(missing):
            column_cache[int(rows[a])] = np.ascontiguousarray(solved[:, q])
    else:
        unit = np.zeros(n)
        for a in missing:
            i = int(rows[a])
            unit[i] = 1.0
            column_cache[i] = np.asarray(base.solve(unit), dtype=float)
            unit[i] = 0.0
    for a, i in enumerate(rows.tolist()):
        w[:, a] = column_cache[i]
    cap = np.eye(rows.size) + np.asarray(delta @ w)
    factors = _capacitance_factors(cap)
    if factors is None:
        return None
    return RowUpdatedSolver(base, w, delta, factors)


def _capacitance_factors(cap: FloatArray) -> tuple[FloatArray, np.ndarray] | None:
    """Return ``scipy.linalg.lu_factor(cap)``'s (lu, piv), or None where ``cap`` is (nearly) singular.

    Nearly: not finite, an exactly zero pivot, or a 1-norm condition estimate (LAPACK ``?gecon``
    from the factors) above ``MAX_CAPACITANCE_CONDITION``.
    """
    if not np.all(np.isfinite(cap)):
        return None
    getrf, gecon = get_lapack_funcs(("getrf", "gecon"), (cap,))
    norm = float(np.abs(cap).sum(axis=0).max())
    lu, piv, info = getrf(cap, overwrite_a=True)  # scipy's lu_factor makes the same call
    if info != 0:
        return None
    rcond, info = gecon(lu, norm, norm="1")
    if info != 0 or not rcond * MAX_CAPACITANCE_CONDITION > 1.0:
        return None
    return lu, piv
