"""Exact solve of a local-plus-window Newton Jacobian by a Schur complement on the window.

The dense-window preconditioner of :mod:`hipwear.newton` (and, without a window, the
semi-system one) is :class:`SchurPreconditioner`: cavitated (identity) rows eliminated first,
the far field by sparse Cholesky (:mod:`hipwear.cholesky`) or SuperLU, the window's dense Schur
complement by a block LU: LAPACK's LU of its window block (for a large window computed while the
helper thread factorises the far field; both release the GIL), then the 3x3 complement of the
eccentricity unknowns, which alone take the far field's coupling (session 21; 129 nodes, one wear
update with the far field always on the helper: the build 80.8 ms on average, the window LU
38.5 ms and the far field 39.8 ms of it, 21.8 ms of those two side by side).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from ._kernels.blocks import split_blocks
from ._kernels.schur_solve import far_field_solve, far_field_solve_many
from ._lapack import lu_solve
from ._parallel import start
from ._sparse import csr
from .cholesky import ScaledSymmetricSolver
from .grid import FloatArray

__all__ = ["SchurPreconditioner"]

_SINGLE_SCHUR_ABOVE = 200  # larger Schur complements are factorised in single precision
# window unknowns above which the far field is factorised on the helper thread beside the window's
# LU (an LU of 600 unknowns in single precision: about 9 ms); below it the helper computes the
# dense block while the far field is factorised here, as the smaller LU would not repay the
# handover (session 21, in-process A/B pairs against the single LU, Head 28: 65 nodes, updates 2-9,
# -4.3 % with the far field always here, +4 to +8 % with it always on the helper; 129 nodes,
# updates 2-4, -5.8 % with this threshold)
_FAR_ON_HELPER_ABOVE = 600


class SchurPreconditioner:
    """Exact solve of the local-plus-window Jacobian by a Schur complement on the window.

    A cavitated node's row is the identity (dP_i = b_i, model.md 3.2), so every cavitated node
    (inside the window or not) is eliminated first: its value is its right-hand side, and its
    columns (sparse couplings, and the elastic couplings of cavitated window columns into the
    window rows, ``dense_zc``) move to the right-hand side.  The remaining unknowns split into the
    sparse part ``f`` (non-cavitated nodes outside the window), factorised by sparse Cholesky
    (``far_field``) or else sparse LU, and the dense Schur complement on ``z`` (the fluid and
    floor nodes of the window, and the eccentricity).  That complement is solved by blocks: the
    window block A11 by LAPACK's LU (partial pivoting within it), the eccentricity rows and
    columns by their 3x3 complement A22 - A21 A11^-1 A12 (model.md 11 item 3: the load balance's
    unknowns).  Without ``exact_border`` only the eccentricity columns take the far field's
    coupling, so a large A11 is factorised here while the far field is factorised on the helper
    thread; with it, A11 waits for the far field.

    Parameters
    ----------
    jac : csr_matrix (m + 3, m + 3)
        Local (sparse) part of the Jacobian, reduced numbering (interior nodes, then X).
    window : ndarray of int
        Reduced indices of the window nodes.
    cavitated : ndarray of bool
        Which window nodes are cavitated.
    dense : ndarray (number of non-cavitated window nodes, window.size), or a future of one
        (a pair of blocks with ``dense_split``)
        Elastic block of the non-cavitated window rows over all window columns (float32 where
        the complement is factorised in single precision, :meth:`factorised_in_single`); or a
        future of one (:func:`hipwear._parallel.start_shared`: computed on the helper thread,
        the rest here), whose remaining tasks this thread takes once the far field's factorisation
        is queued behind them.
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
        ``dense`` is a pair of blocks (or a future of one): its columns of the non-cavitated window
        nodes, then those of the cavitated ones (each in window order), instead of one block in
        window order: no column gather of the dense block.  A first block that is C-ordered and
        of the complement's precision becomes the window block A11 and is overwritten by its
        LU factors (no copy).
    far_single : bool
        Factorise a far field that SuperLU takes in single precision (:class:`_SuperLU`):
        the semi-system's (:meth:`hipwear.preconditioners.PreconditionerBuilder.semi_system`),
        which leaves the elastic couplings to GMRES anyway.  Measured on two semi-system
        matrices of a 257-node wear update (65025 and 38299 unknowns): 77.6 / 37.3 ms against
        116.1 / 56.3 ms to factorise, 2.64 / 1.31 ms against 3.95 / 2.44 ms per solve.
    """

    def __init__(
        self,
        jac: sp.csr_matrix,
        window: np.ndarray,
        cavitated: np.ndarray,
        dense: FloatArray | tuple[FloatArray, FloatArray],
        cavitated_all: np.ndarray,
        m: int,
        exact_border: bool,
        far_field: tuple[FloatArray, np.ndarray] | None = None,
        dense_split: bool = False,
        far_single: bool = False,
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
        present = np.zeros(z.size, dtype=bool)
        present[fz[1]] = True
        nz_cols = np.flatnonzero(present)  # the window columns the far field couples to, ascending
        if not exact_border:
            # keep the eccentricity columns exact, drop the window-border couplings (GMRES restores
            # them): one RHS per border node would cost more than the rest of the build
            nz_cols = nz_cols[nz_cols >= n_w]
        self.nz_cols = nz_cols
        # the far field's factorisation and its solves for the coupled columns: for a large window
        # on the helper thread (queued behind the dense block's tasks) while the window's LU is
        # computed here, else here while the helper computes the dense block
        far_rows = None if far_field is None else (far_field[0][f], far_field[1][f])
        far_args = (ff, fz, f.size, nz_cols, far_rows, far_single)
        far_job = start(_far_field_part, *far_args) if n_w > _FAR_ON_HELPER_ABOVE else None
        far: Any = _far_field_part(*far_args) if far_job is None else None  # (solver, y) here
        if not isinstance(dense, (np.ndarray, tuple)):
            dense = dense.result()  # its tasks shared with the helper thread
        # a large complement is assembled and factorised in single precision (about twice as
        # fast; it only preconditions: GMRES on the exact double-precision Jacobian sets the
        # accuracy)
        self.single = self.factorised_in_single(n_w)
        dtype = np.float32 if self.single else float
        if isinstance(dense, tuple) != dense_split:
            raise ValueError("the Schur preconditioner takes a pair of dense blocks exactly with dense_split")
        if isinstance(dense, tuple):
            dense_keep, dense_cav = dense
            self.dense_zc = np.ascontiguousarray(dense_cav, dtype=float)
        else:
            dense_keep, self.dense_zc = dense[:, keep], np.ascontiguousarray(dense[:, cavitated], dtype=float)
        # the complement by blocks: A11 (the window nodes) and the eccentricity's rows and columns
        # (the border: A12 and A22 in ``border``, A21 in ``a_21``, double precision); A11 is kept
        # C-ordered and LAPACK factorises its transpose in place (no Fortran-order copy: 8-10 ms
        # of a 1330-node window at 129 nodes); a split block of that order is A11 itself
        # (overwritten), else A11 is a copy
        in_place = dense_split and dense_keep.dtype == dtype and dense_keep.flags.c_contiguous
        a_11 = dense_keep if in_place else np.array(dense_keep, dtype=dtype)
        border = np.zeros((z.size, z.size - n_w))
        a_21 = np.zeros((z.size - n_w, n_w))
        zz_rows, zz_cols, zz_vals = zz  # positions are unique (duplicates summed)
        in_11 = (zz_rows < n_w) & (zz_cols < n_w)
        a_11[zz_rows[in_11], zz_cols[in_11]] += zz_vals[in_11]
        right = zz_cols >= n_w
        border[zz_rows[right], zz_cols[right] - n_w] = zz_vals[right]
        below = (zz_rows >= n_w) & ~right
        a_21[zz_rows[below] - n_w, zz_cols[below]] = zz_vals[below]
        self.a_zf = a_zf
        self.n_w = n_w

        def take_far_field() -> None:
            # the far field's factorisation, and its coupling -A_zf A_ff^-1 A_fz subtracted from
            # the complement's coupled columns (window columns only with exact borders)
            self.lu_ff, self.y = far if far_job is None else far_job.result()
            change = a_zf @ self.y
            in_window = nz_cols < n_w
            if np.any(in_window):
                a_11[:, nz_cols[in_window]] -= change[:n_w, in_window].astype(a_11.dtype)
                a_21[:, nz_cols[in_window]] -= change[n_w:, in_window]
            border[:, nz_cols[~in_window] - n_w] -= change[:, ~in_window]

        exact = bool(np.any(nz_cols < n_w))  # the exact border: the window block needs the far field
        if exact:
            take_far_field()
        # A11 by LAPACK here (for a large window while the far field is factorised on the helper
        # thread), then the 3x3 complement S = A22 - A21 A11^-1 A12, after the far field's correction
        self.lu_11 = sla.lu_factor(a_11.T, check_finite=False, overwrite_a=True) if n_w else None
        if not exact:
            take_far_field()
        self.a_21 = a_21
        self.g = self._solve_11(border[:n_w]) if n_w else np.zeros((0, z.size - n_w))
        # the 3x3 complement's inverse, explicitly (one small product per solve)
        self.s_inv = np.linalg.inv(border[n_w:] - a_21 @ self.g)

    def _solve_11(self, rhs: FloatArray) -> FloatArray:
        """Return A11^-1 rhs (the window block; in single precision where it was factorised so)."""
        lu_11 = self.lu_11
        assert lu_11 is not None  # called only with window nodes
        if self.single:
            return lu_solve(lu_11, rhs.astype(np.float32), trans=1).astype(float)
        return lu_solve(lu_11, rhs.astype(float, copy=False), trans=1)

    @staticmethod
    def factorised_in_single(window_unknowns: int) -> bool:
        """Whether the Schur complement of this many non-cavitated window nodes (and X) is float32."""
        return window_unknowns + 3 > _SINGLE_SCHUR_ABOVE

    @property
    def nbytes(self) -> int:
        """Approximate memory held by the factorisations and the stored blocks (bytes)."""
        total = self.y.nbytes + self.dense_zc.nbytes + self.a_21.nbytes + self.g.nbytes + self.s_inv.nbytes
        if self.lu_11 is not None:
            total += self.lu_11[0].nbytes + self.lu_11[1].nbytes
        total += self.lu_ff.nbytes
        for mat in (self.a_fc, self.a_zc, self.a_zf):
            total += mat.data.nbytes + mat.indices.nbytes + mat.indptr.nbytes
        return int(total + self.f.nbytes + self.z.nbytes + self.c.nbytes)

    def solve(self, b: FloatArray) -> FloatArray:
        """Return M^-1 b (b in reduced numbering: the interior nodes, then X)."""
        return self._solve(np.asarray(b).ravel(), far_field_solve)

    def solve_many(self, b: FloatArray) -> FloatArray:
        """Return M^-1 B for the columns of B (reduced numbering down the rows; shape (N, k)).

        One pass over the factorisations for all k columns (the far field in one compiled call,
        the window block by one multi-column LAPACK solve): the columns M^-1 e_i of a row update
        (:func:`hipwear.row_update.row_updated`).  Equal to :meth:`solve` of each column up to
        rounding.  Measured, 129 nodes, late wear update: 0.17-0.29 ms per column in batches of
        40 against 0.41-0.65 ms one by one.
        """
        b = np.asarray(b)
        if b.ndim != 2:
            raise ValueError(f"solve_many needs a 2-D right-hand side (N, k), got shape {b.shape}")
        return self._solve(b, far_field_solve_many)

    def _solve(self, b: FloatArray, far_kernel: Callable[..., None]) -> FloatArray:
        """M^-1 b for b of shape (N,) (``far_field_solve``) or (N, k) (``far_field_solve_many``)."""
        xc = b[self.c]
        chol = self.lu_ff
        tail = b.shape[1:]
        if isinstance(chol, ScaledSymmetricSolver):  # the far-field half in one compiled call
            b = np.ascontiguousarray(b, dtype=float)
            yf = np.empty((self.f.size, *tail))
            rhs = np.empty((self.z.size, *tail))
            fc, zc, zf = self.a_fc, self.a_zc, self.a_zf
            factor = chol.chol
            far_kernel(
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
        n_w = self.n_w
        zz = np.empty((self.z.size, *tail))
        if n_w:
            w = self._solve_11(rhs[:n_w])
            x_2 = self.s_inv @ (rhs[n_w:] - self.a_21 @ w)
            np.subtract(w, self.g @ x_2, out=zz[:n_w])
        else:
            x_2 = self.s_inv @ rhs
        zz[n_w:] = x_2
        xf = yf - self.y @ zz[self.nz_cols] if self.nz_cols.size else yf
        out = np.empty_like(b, dtype=float)
        out[self.c] = xc
        out[self.f] = xf
        out[self.z] = zz
        return out


_Block = tuple[np.ndarray, np.ndarray, np.ndarray]


class _SuperLU:
    """SuperLU's factorisation of the far field, with its size counted once.

    SuperLU builds L and U anew at every access (2.5 ms per size query at 257 nodes).
    ``single``: the matrix was rounded to float32 before the factorisation; a solve then rounds
    the right-hand side to float32 and returns float64 (a preconditioner's accuracy: GMRES runs
    on the exact double-precision Jacobian).
    """

    def __init__(self, lu: Any, single: bool) -> None:
        self._lu = lu
        self.single = single
        self._nbytes: int | None = None

    @property
    def nbytes(self) -> int:
        """Approximate memory held by the factors (bytes), counted at the first query only.

        Lazily: a solve that keeps nothing (no :class:`~hipwear.preconditioners.SolveMemory`)
        never asks, and L and U are not built for it.
        """
        if self._nbytes is None:
            lu = self._lu
            self._nbytes = int((lu.L.nnz + lu.U.nnz) * (8 if self.single else 12) + 2 * lu.perm_c.nbytes)
        return self._nbytes

    def solve(self, b: FloatArray) -> FloatArray:
        """Return A^-1 b (float64) for b of shape (n,) or (n, k)."""
        if self.single:
            return np.asarray(self._lu.solve(np.asarray(b, dtype=np.float32)), dtype=float)
        return np.asarray(self._lu.solve(b))


def _far_field_part(
    ff: _Block,
    fz: _Block,
    n_f: int,
    nz_cols: np.ndarray,
    far_field: tuple[FloatArray, np.ndarray] | None,
    single: bool = False,
) -> tuple[Any, FloatArray]:
    """Return the far field's factorisation and its solves for the coupled window columns ``nz_cols``.

    Sparse Cholesky (:class:`~hipwear.cholesky.ScaledSymmetricSolver`) where ``far_field`` gives
    the row scale and elimination rank of a symmetric positive definite block (its positions
    are those of the far-field nodes), else, or where a pivot is not positive, SuperLU (in single
    precision with ``single``; :class:`_SuperLU`).
    """
    solver: Any = None
    if far_field is not None:
        row_scale, rank = far_field
        try:
            solver = ScaledSymmetricSolver(ff[0], ff[1], ff[2], row_scale, rank)
        except np.linalg.LinAlgError:  # not symmetric positive definite after all: LU
            solver = None
    if solver is None:
        # minimum degree on A + A^T: the fluid rows are 5-point stencils, nearly symmetric in
        # structure (fewer fill-ins and a faster factorisation than COLAMD)
        values = ff[2].astype(np.float32) if single else ff[2]
        solver = spl.splu(
            sp.csc_matrix((values, (ff[0], ff[1])), shape=(n_f, n_f)),
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.1,
            options={"SymmetricMode": True},
        )
        solver = _SuperLU(solver, single)
    y = solver.solve(_dense_columns(fz, n_f, nz_cols)) if nz_cols.size else np.zeros((n_f, 0))
    return solver, y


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
