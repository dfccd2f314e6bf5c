"""Sparse Cholesky solves of the far-field Reynolds block, in a fixed minimum-degree order.

The dense-window preconditioner of :mod:`hipwear.ehl` factorises, at every rebuild, the local
Jacobian of the fluid nodes outside its window: dr/dP of the Poiseuille terms alone (the wedge
and squeeze terms depend on H only, and dr/dH enters only in the window).  Row i of it is
sin(theta_i) times a row of a symmetric negative definite matrix (the face mobilities of the
five-point stencil, model.md 3.3, are shared by the two nodes of a face), so

    A = -S C,   S = diag(sin theta_i),   C symmetric positive definite,

and A x = b is C x = -b / S: a Cholesky factorisation instead of a pivoting LU.  The order is a
minimum-degree order of the whole interior grid, computed once per grid and restricted to the
block's nodes, so no ordering is computed per factorisation.
Measured at 65 nodes (2071 far-field nodes, Head 28 in a wear update): see
docs/performance-log.md, session 12.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from ._kernels import cholesky as kern
from ._kernels.blocks import upper_csc
from .grid import FloatArray

__all__ = ["ScaledSymmetricSolver", "SparseCholesky", "grid_elimination_rank"]


@lru_cache(maxsize=8)
def grid_elimination_rank(n0: int, n1: int) -> np.ndarray:
    """Return the elimination rank of each node of an n0 x n1 five-point grid (flat i*n1 + j).

    Multiple minimum degree on the grid's Laplacian (SuperLU's ``MMD_AT_PLUS_A``; Liu 1985, ACM
    TOMS 11:141), computed once per grid.  Restricted to the far-field nodes of one
    factorisation it leaves about as little fill as an ordering of that block itself: 27105
    nonzeros in L at 65 nodes (2071 far-field nodes) against 26680 per factor of SuperLU's own
    LU, and 41392 with a plain nested dissection.
    """
    size = n0 * n1
    idx = np.arange(size).reshape(n0, n1)
    pairs = [(idx[:, :-1].ravel(), idx[:, 1:].ravel()), (idx[:-1, :].ravel(), idx[1:, :].ravel())]
    rows = np.concatenate([np.arange(size)] + [p for a, b in pairs for p in (a, b)])
    cols = np.concatenate([np.arange(size)] + [p for a, b in pairs for p in (b, a)])
    vals = np.concatenate([np.full(size, 4.0), -np.ones(rows.size - size)])
    lap = sp.csc_matrix((vals, (rows, cols)), shape=(size, size))
    lu = spl.splu(lap, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    rank = np.asarray(lu.perm_c, dtype=np.int64).copy()
    rank.setflags(write=False)
    return rank


class SparseCholesky:
    """C = L L^T of a sparse symmetric positive definite matrix, in the order given (no pivoting).

    Parameters
    ----------
    indptr, indices, data : ndarray
        C in compressed-column form (row indices in any order within a column; only the upper
        triangle is read).

    Raises
    ------
    np.linalg.LinAlgError
        A pivot is not positive: the matrix is not positive definite.
    """

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, data: FloatArray) -> None:
        n = indptr.size - 1
        cp = np.ascontiguousarray(indptr, dtype=np.int64)
        ci = np.ascontiguousarray(indices, dtype=np.int64)
        cx = np.ascontiguousarray(data, dtype=float)
        parent = np.empty(n, dtype=np.int64)
        counts = np.empty(n, dtype=np.int64)
        kern.symbolic(cp, ci, parent, counts)
        lp = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=lp[1:])
        li = np.empty(lp[-1], dtype=np.int64)
        lx = np.empty(lp[-1])
        if not kern.numeric(cp, ci, cx, parent, lp, li, lx):
            raise np.linalg.LinAlgError("the matrix is not positive definite (a pivot <= 0)")
        self.n = n
        self.lp, self.li, self.lx = lp, li, lx

    @classmethod
    def from_matrix(cls, matrix: sp.spmatrix) -> SparseCholesky:
        """Factorise a scipy sparse matrix."""
        csc = sp.csc_matrix(matrix)
        return cls(csc.indptr, csc.indices, csc.data)

    @property
    def nnz(self) -> int:
        """Nonzeros of L."""
        return int(self.lp[-1])

    @property
    def nbytes(self) -> int:
        """Memory held by the factor (bytes)."""
        return int(self.lp.nbytes + self.li.nbytes + self.lx.nbytes)

    def solve(self, b: FloatArray) -> FloatArray:
        """Return C^-1 b for b of shape (n,) or (n, m)."""
        arr = np.array(b, dtype=float, order="C")
        if self.n == 0:  # an empty block (no far-field nodes)
            return arr
        col = arr.reshape(self.n, -1)
        kern.solve_in_place(self.lp, self.li, self.lx, col)
        return col.reshape(arr.shape)


class ScaledSymmetricSolver:
    """Solves with A = -diag(s) C (C symmetric positive definite), factorised in a given order.

    Parameters
    ----------
    row, col, val : ndarray
        The entries of A (n x n; no repeated positions).
    row_scale : ndarray (n,)
        s > 0, such that -A / s (row-wise) is symmetric positive definite.
    rank : ndarray (n,)
        Elimination rank of each row and column (any distinct sortable values).

    Raises
    ------
    np.linalg.LinAlgError
        -A / s is not positive definite.
    """

    def __init__(
        self, row: np.ndarray, col: np.ndarray, val: FloatArray, row_scale: FloatArray, rank: np.ndarray
    ) -> None:
        n = row_scale.size
        perm = np.argsort(rank, kind="stable")  # position q in the order holds node perm[q]
        inv = np.empty(n, dtype=np.int64)
        inv[perm] = np.arange(n)
        self.scale = np.ascontiguousarray(row_scale, dtype=float)
        # the upper triangle of C = -A / s in the elimination order, as compressed columns (one pass)
        indptr, indices, data = upper_csc(
            np.ascontiguousarray(row, dtype=np.int64),
            np.ascontiguousarray(col, dtype=np.int64),
            np.ascontiguousarray(val, dtype=float),
            self.scale,
            inv,
        )
        self.chol = SparseCholesky(indptr, indices, data)
        self.perm = perm

    @property
    def nbytes(self) -> int:
        """Memory held by the factor and the permutation (bytes)."""
        return int(self.chol.nbytes + self.perm.nbytes + self.scale.nbytes)

    def solve(self, b: FloatArray) -> FloatArray:
        """Return A^-1 b for b of shape (n,) or (n, m)."""
        arr = np.asarray(b, dtype=float)
        scale = self.scale if arr.ndim == 1 else self.scale[:, None]
        rhs = (-arr / scale)[self.perm]
        out = np.empty_like(rhs)
        out[self.perm] = self.chol.solve(rhs)
        return out
