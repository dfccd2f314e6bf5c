"""Exact solve of a local-plus-window Newton Jacobian by a Schur complement on the window.

The dense-window preconditioner of :mod:`hipwear.newton` (and, without a window, the
semi-system one) is :class:`SchurPreconditioner`: cavitated (identity) rows eliminated first,
the far field by sparse Cholesky (:mod:`hipwear.cholesky`) or SuperLU, the window's dense Schur
complement by LAPACK's LU.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from ._kernels.blocks import split_blocks
from ._kernels.schur_solve import far_field_solve
from ._sparse import csr
from .cholesky import ScaledSymmetricSolver
from .grid import FloatArray

__all__ = ["SchurPreconditioner"]

_SINGLE_SCHUR_ABOVE = 200  # larger Schur complements are factorised in single precision


class SchurPreconditioner:
    """Exact solve of the local-plus-window Jacobian by a Schur complement on the window.

    A cavitated node's row is the identity (dP_i = b_i, model.md 3.2), so every cavitated node
    (inside the window or not) is eliminated first: its value is its right-hand side, and its
    columns (sparse couplings, and the elastic couplings of cavitated window columns into the
    window rows, ``dense_zc``) move to the right-hand side.  The remaining unknowns split into the
    sparse part ``f`` (non-cavitated nodes outside the window), factorised by sparse Cholesky
    (``far_field``) or else sparse LU, and the dense Schur complement on ``z`` (the fluid and
    floor nodes of the window, and the eccentricity).

    Parameters
    ----------
    jac : csr_matrix (m + 3, m + 3)
        Local (sparse) part of the Jacobian, reduced numbering (interior nodes, then X).
    window : ndarray of int
        Reduced indices of the window nodes.
    cavitated : ndarray of bool
        Which window nodes are cavitated.
    dense : ndarray (number of non-cavitated window nodes, window.size), or a future of one
        Elastic block of the non-cavitated window rows over all window columns (float32 where
        the complement is factorised in single precision, :meth:`factorised_in_single`); or a
        future of one (:func:`hipwear._parallel.start_shared`: computed on the helper thread,
        the rest here), waited for only after the sparse part is factorised.
    cavitated_all : ndarray of int
        Reduced indices of all cavitated nodes (identity rows of ``jac``).
    m : int
        Number of interior nodes.
    exact_border : bool
        Keep the couplings of the window with its sparse border exactly (one sparse solve per
        border node: the preconditioner is then the exact inverse, as its unit test checks),
        else only the eccentricity columns (the solver's choice).
    far_field : (ndarray, ndarray), optional
        (row scale s, elimination rank) of every reduced node, when ``jac`` restricted to ``f``
        is -diag(s) times a symmetric positive definite matrix (the fluid rows' dr/dP,
        :attr:`hipwear.reynolds.ReynoldsOperator.poiseuille_row_scale`): then a sparse Cholesky
        in that order (:class:`hipwear.cholesky.ScaledSymmetricSolver`; 2071 far-field nodes at
        65 nodes: 1.2-1.3 ms against 2.2-2.3 ms for SuperLU's LU), else, or where a pivot is not
        positive, SuperLU.
    dense_split : bool
        ``dense``'s columns are the non-cavitated window nodes, then the cavitated ones (each
        in window order), instead of the window order: no column gather of the dense block.
    """

    def __init__(
        self,
        jac: sp.csr_matrix,
        window: np.ndarray,
        cavitated: np.ndarray,
        dense: FloatArray,
        cavitated_all: np.ndarray,
        m: int,
        exact_border: bool,
        far_field: tuple[FloatArray, np.ndarray] | None = None,
        dense_split: bool = False,
    ) -> None:
        size = jac.shape[0]
        keep = ~cavitated
        n_w = int(np.count_nonzero(keep))
        z = np.concatenate([window[keep], np.arange(m, m + 3)])
        c = np.asarray(cavitated_all, dtype=np.int64)
        sparse_part = np.ones(size, dtype=bool)
        sparse_part[z] = False
        sparse_part[c] = False
        f = np.flatnonzero(sparse_part)
        self.f, self.z, self.c = f, z, c
        self.cav_cols = window[cavitated]
        ff, fz, zz, fc, zf, zc = _split_blocks(sp.csr_matrix(jac), f, z, c)
        self.a_fc = _csr(fc, (f.size, c.size))
        self.a_zc = _csr(zc, (z.size, c.size))
        a_zf = _csr(zf, (z.size, f.size))
        self.lu_ff: Any = None
        if far_field is not None:
            row_scale, rank = far_field
            try:
                self.lu_ff = ScaledSymmetricSolver(ff[0], ff[1], ff[2], row_scale[f], rank[f])
            except np.linalg.LinAlgError:  # not symmetric positive definite after all: LU
                self.lu_ff = None
        if self.lu_ff is None:
            # minimum degree on A + A^T: the fluid rows are 5-point stencils, nearly symmetric in
            # structure (fewer fill-ins and a faster factorisation than COLAMD)
            self.lu_ff = spl.splu(
                sp.csc_matrix((ff[2], (ff[0], ff[1])), shape=(f.size, f.size)),
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.1,
                options={"SymmetricMode": True},
            )
        present = np.zeros(z.size, dtype=bool)
        present[fz[1]] = True
        nz_cols = np.flatnonzero(present)  # the window columns the far field couples to, ascending
        if not exact_border:
            # keep the eccentricity columns exact, drop the window-border couplings (GMRES restores
            # them): one RHS per border node would cost more than the rest of the build
            nz_cols = nz_cols[nz_cols >= n_w]
        self.nz_cols = nz_cols
        y = np.zeros((f.size, 0))
        if nz_cols.size:
            y = self.lu_ff.solve(_dense_columns(fz, f.size, nz_cols))
        self.y = y
        if not isinstance(dense, np.ndarray):
            dense = dense.result()  # computed on the helper thread meanwhile
        if dense_split:
            dense_keep, self.dense_zc = dense[:, :n_w], np.ascontiguousarray(dense[:, n_w:], dtype=float)
        else:
            dense_keep, self.dense_zc = dense[:, keep], np.ascontiguousarray(dense[:, cavitated], dtype=float)
        # a large complement is assembled and factorised in single precision (about twice as
        # fast; it only preconditions: GMRES on the exact double-precision Jacobian sets the
        # accuracy)
        self.single = self.factorised_in_single(n_w)
        schur = np.empty((z.size, z.size), dtype=np.float32 if self.single else float)
        schur[:n_w, :n_w] = dense_keep
        schur[:n_w, n_w:] = 0.0
        schur[n_w:] = 0.0
        zz_rows, zz_cols, zz_vals = zz
        schur[zz_rows, zz_cols] += zz_vals  # positions are unique (duplicates summed)
        if nz_cols.size:
            schur[:, nz_cols] -= a_zf @ y
        self.a_zf = a_zf
        self.n_w = n_w
        self.lu_s = sla.lu_factor(schur, check_finite=False, overwrite_a=True)

    @staticmethod
    def factorised_in_single(window_unknowns: int) -> bool:
        """Whether the Schur complement of this many non-cavitated window nodes (and X) is float32."""
        return window_unknowns + 3 > _SINGLE_SCHUR_ABOVE

    @property
    def nbytes(self) -> int:
        """Approximate memory held by the factorisations and the stored blocks (bytes)."""
        total = self.lu_s[0].nbytes + self.lu_s[1].nbytes + self.y.nbytes + self.dense_zc.nbytes
        if isinstance(self.lu_ff, ScaledSymmetricSolver):
            total += self.lu_ff.nbytes
        else:
            total += (self.lu_ff.L.nnz + self.lu_ff.U.nnz) * 12 + 2 * self.lu_ff.perm_c.nbytes
        for mat in (self.a_fc, self.a_zc, self.a_zf):
            total += mat.data.nbytes + mat.indices.nbytes + mat.indptr.nbytes
        return int(total + self.f.nbytes + self.z.nbytes + self.c.nbytes)

    def solve(self, b: FloatArray) -> FloatArray:
        """Return M^-1 b (b in reduced numbering: the interior nodes, then X)."""
        b = np.asarray(b).ravel()
        xc = b[self.c]
        chol = self.lu_ff
        if isinstance(chol, ScaledSymmetricSolver):  # the far-field half in one compiled call
            b = np.ascontiguousarray(b, dtype=float)
            yf = np.empty(self.f.size)
            rhs = np.empty(self.z.size)
            fc, zc, zf = self.a_fc, self.a_zc, self.a_zf
            factor = chol.chol
            far_field_solve(
                b,
                self.c,
                self.f,
                self.z,
                fc.indptr,
                fc.indices,
                fc.data,
                chol.scale,
                chol.perm,
                factor.lp,
                factor.li,
                factor.lx,
                zc.indptr,
                zc.indices,
                zc.data,
                zf.indptr,
                zf.indices,
                zf.data,
                yf,
                rhs,
            )
        else:
            yf = self.lu_ff.solve(b[self.f] - self.a_fc @ xc)
            rhs = b[self.z] - self.a_zc @ xc - self.a_zf @ yf
        if self.cav_cols.size:
            rhs[: self.n_w] -= self.dense_zc @ b[self.cav_cols]
        if self.single:
            zz = sla.lu_solve(self.lu_s, rhs.astype(np.float32), check_finite=False).astype(float)
        else:
            zz = sla.lu_solve(self.lu_s, rhs, check_finite=False)
        xf = yf - self.y @ zz[self.nz_cols] if self.nz_cols.size else yf
        out = np.empty_like(b)
        out[self.c] = xc
        out[self.f] = xf
        out[self.z] = zz
        return out


_Block = tuple[np.ndarray, np.ndarray, np.ndarray]


def _split_blocks(
    jac: sp.csr_matrix, f: np.ndarray, z: np.ndarray, c: np.ndarray
) -> tuple[_Block, _Block, _Block, _Block, _Block, _Block]:
    """Return the blocks ff, fz, zz (triplets) and fc, zf, zc (compressed rows) of ``jac``.

    ``f``, ``z`` and ``c`` partition the reduced indices, each ascending
    (:func:`hipwear._kernels.blocks.split_blocks`).
    """
    for name, idx in (("f", f), ("z", z), ("c", c)):
        if idx.size > 1 and np.any(idx[1:] <= idx[:-1]):
            raise ValueError(f"the Schur preconditioner's {name} indices must be ascending (a sorted window)")
    jac.sum_duplicates()  # canonical rows: ascending columns, no repeats
    size = jac.shape[0]
    group = np.full(size, -1, dtype=np.int64)
    pos = np.zeros(size, dtype=np.int64)
    for g, idx in enumerate((f, z, c)):
        group[idx] = g
        pos[idx] = np.arange(idx.size)
    indptr = np.asarray(jac.indptr, dtype=np.int64)
    indices = np.asarray(jac.indices, dtype=np.int64)
    ff, fz, zz, fc, zf, zc = split_blocks(indptr, indices, jac.data, group, pos, f.size, z.size)
    return ff, fz, zz, fc, zf, zc


def _csr(block: _Block, shape: tuple[int, int]) -> sp.csr_matrix:
    """Return an (indptr, indices, values) block as a CSR matrix."""
    indptr, indices, values = block
    return csr(values, indices, indptr, shape)


def _dense_columns(block: _Block, n_rows: int, cols: np.ndarray) -> FloatArray:
    """Return columns ``cols`` (sorted positions) of a triplet block as a dense (n_rows, cols.size) array."""
    rows, columns, values = block
    at = np.minimum(np.searchsorted(cols, columns), cols.size - 1)
    k = np.flatnonzero(cols[at] == columns)
    out = np.zeros((n_rows, cols.size))
    out[rows[k], at[k]] = values[k]
    return out
