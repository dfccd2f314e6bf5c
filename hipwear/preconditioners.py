"""Preconditioners of the Newton equations (:mod:`hipwear.newton`), and what solves may keep of them.

:class:`PreconditionerBuilder` builds, for one linearisation of the semismooth system, either the
exact solve of the local Jacobian plus the dense elastic block of a contact window
(:meth:`PreconditionerBuilder.dense_window`: the window's deformation couplings by the kernel,
the far field by sparse Cholesky) or, for windows above ``hipwear.newton``'s dense limit, the
semi-system (:meth:`PreconditionerBuilder.semi_system`: the elastic self-term D00 in every
dr/dH entry, Hu & Zhu 2000); both factorised by :class:`hipwear.schur.SchurPreconditioner`.
:meth:`PreconditionerBuilder.row_updated` replaces the rows of the nodes that changed kind in a
kept one (Woodbury, :mod:`hipwear.row_update`).  :class:`SolveMemory` keeps preconditioners from
one gait cycle to the next.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import scipy.sparse as sp

from . import row_update
from ._kernels.blocks import compact_rows, row_delta
from ._kernels.elastic import gather_influence
from ._parallel import start_shared
from ._sparse import csr
from .cholesky import grid_elimination_rank
from .errors import InvalidParameterError
from .grid import FloatArray
from .row_update import RowUpdatedSolver
from .schur import SchurPreconditioner
from .steady_problem import CAVITATED, FLOOR, FLUID

if TYPE_CHECKING:
    from .steady_problem import SteadyProblem

__all__ = [
    "MEMORY_BUDGET_MB",
    "MEMORY_GRID_LIMIT",
    "KeptPreconditioner",
    "Linearisation",
    "Preconditioner",
    "PreconditionerBuilder",
    "SolveMemory",
]

# what a Newton direction is preconditioned with: a factorisation, or one with rows replaced
Preconditioner: TypeAlias = "SchurPreconditioner | RowUpdatedSolver"

_DENSE_BLOCK = 256  # columns per task when the dense elastic block is assembled (two threads)
# up to this many kind changes update the kept preconditioner's rows (else rebuild).  Session 40,
# since the new columns of a row update are solved in one batch (solve_many): 128 instead of 8
# (session 15's choice, when each column was a solve of its own).  In-process pairs resumed from
# a 1.2 MC Head 28 file (three updates, all fresh builds): 129 nodes 330 against 449 builds,
# 1339 against 1320 GMRES iterations, 17.3 against 20.1 s (mean of four alternating pairs, each
# faster; with the worker process, four updates, three pairs: 16.5 against 20.7 s); 65 nodes 615
# against 682 builds, time even; late updates (at 15 MC) 224 against 241 builds at 129 nodes,
# time even, the same work at 65.  Full 129-node runs: not conclusive (docs/performance-log.md)
_ROW_UPDATE_MAX = 128
# ... and of one stored by an earlier cycle or update (SolveMemory), tuned on its own (sessions
# 27-28, when the bound above was 8; since session 40 the two are equal).  Most of its changed
# nodes are far-field nodes on the cavitation boundary, degenerate there (P and r both near zero)
# and flipping back and forth between updates, so their columns M^-1 e_i, kept with the
# preconditioner, serve again.
# Session 27 (late 129-node lineage updates resumed at 15 MC, runs of 5): 32 against 8,
# 7.7-8.0 s per update against 9.9-11.0 s.  Session 28 (runs of 10 late updates): 128 against 32,
# 129 nodes 62.5 against 72.4 s, 65 nodes 8.31 and 8.28 against 9.05 and 8.96 s; 256 as 128
_STORED_ROW_UPDATE_MAX = 128
# Default bound (MB) on what a SolveMemory keeps (grids up to MEMORY_GRID_LIMIT).  A late 129-node
# Head 28 update stores 1.58-1.94 GB (100 steps: factorisations 1.2-1.3 GB, linearisations 0.26,
# row-update columns up to 0.41); with the former 1536 MB, 15-25 of its steps found nothing stored
# and built afresh.  Session 29, 24 late updates resumed at 15 MC, alternating: 3072 MB 71.6-74.7 s
# against 82.3-82.5 s with 1536, peak resident memory 3.02 against 2.67 GB
MEMORY_BUDGET_MB = 3072.0
MEMORY_GRID_LIMIT = 129  # above this grid the transient driver keeps nothing unless asked


class SolveMemory:
    """What a sequence of related solves may reuse: the same time step of successive gait cycles.

    Each entry, under a key (the step index), holds the preconditioner of the last build of that
    step's solves, with the window, node kinds and (trimmed) linearisation it was built at
    (:class:`KeptPreconditioner`), and its reference merit (the convergence scale,
    :meth:`hipwear.newton.NewtonSolver.reference_merit`).  In a periodic cycle the Jacobian of
    step k barely changes from one cycle to the next, so the stored factorisation preconditions
    the next cycle's step k as well as a fresh one (measured, 129 nodes: 0.21 GMRES iterations per
    Newton iteration either way) and its build (about 60 % of a warm step) is saved; the nodes
    whose kind changed since the build get their rows replaced
    (:meth:`PreconditionerBuilder.row_updated`).  A stale preconditioner only costs GMRES
    iterations, never accuracy (GMRES runs on the exact Jacobian); one that needed more than
    ``hipwear.newton._STORED_REBUILD`` of them is dropped, and the next build (the next Newton
    iteration, or the same step of the next cycle) is stored instead.

    The owner decides what survives a change of geometry: the transient driver clears the memory
    at the start of every :meth:`~hipwear.transient.CycleSolver.run` unless asked to keep it
    (``keep_memory``: :class:`hipwear.Simulation` keeps it across a few wear updates, its
    preconditioner lineage, and resumes a run from the lineage's start, so that a resumed run
    repeats an uninterrupted one exactly), the reference merits with it: within a lineage the
    reference of its first update serves the later ones, whose wear gap differs by a few updates'
    wear (session 29: the references of 16 late 65-node updates move by -5 to +14 % from the first
    to the last; kept over a lineage, 16 late updates -4.2 % at 65 nodes and 8 updates -2.6 % at
    129, the volumes equal to 5e-8 relative).

    Parameters
    ----------
    budget_mb : float
        Largest total size of the stored preconditioners (MB, :attr:`KeptPreconditioner.nbytes`
        when stored); entries that would exceed it are not stored (those steps then build their
        preconditioner every cycle).  Measured per gait cycle of 100 steps (Head 28): 0.12 GB at
        65 nodes, 0.97 GB at 129 early in a wear run and 1.6-1.9 GB late, with the linearisations
        and row-update columns kept (about 8 times more per grid doubling: the dense Schur
        complement grows with the square of the contact's nodes).
    """

    def __init__(self, budget_mb: float = MEMORY_BUDGET_MB) -> None:
        if not (math.isfinite(budget_mb) and budget_mb >= 0):
            raise InvalidParameterError(f"budget_mb = {budget_mb!r} must be a non-negative number of MB")
        self.budget_bytes = int(budget_mb * 1e6)
        self._preconditioners: dict[Any, KeptPreconditioner] = {}
        self._sizes: dict[Any, int] = {}
        self._references: dict[Any, float] = {}
        self.nbytes = 0

    def __len__(self) -> int:
        return len(self._preconditioners)

    def clear(self) -> None:
        """Forget everything (the geometry changed)."""
        self._preconditioners.clear()
        self._sizes.clear()
        self._references.clear()
        self.nbytes = 0

    def preconditioner(self, key: Any) -> KeptPreconditioner | None:
        """Return the stored preconditioner of ``key`` (None if there is none)."""
        return self._preconditioners.get(key)

    def store_preconditioner(self, key: Any, kept: KeptPreconditioner) -> None:
        """Keep ``kept`` under ``key`` if the budget allows (replacing the old one, or re-sized).

        A memory without a budget (above ``MEMORY_GRID_LIMIT``) stores nothing and does not ask
        the size: SuperLU builds its L and U to count them (257 nodes: 5 ms per build, 0.70 s of
        a late 52 s update in session 34's profile).
        """
        self.discard(key)
        if self.budget_bytes == 0:
            return
        size = kept.nbytes
        if self.nbytes + size <= self.budget_bytes:
            self._preconditioners[key] = kept
            self._sizes[key] = size
            self.nbytes += size

    def discard(self, key: Any) -> None:
        """Forget the preconditioner of ``key`` (it no longer preconditions well)."""
        if self._preconditioners.pop(key, None) is not None:
            self.nbytes -= self._sizes.pop(key)

    def reference(self, key: Any) -> float | None:
        """Return the stored reference merit of ``key`` (None if there is none)."""
        return self._references.get(key)

    def store_reference(self, key: Any, value: float) -> None:
        """Keep the reference merit of ``key``."""
        self._references[key] = value


@dataclass
class Linearisation:
    """The Jacobian of one iterate (reduced numbering, see :meth:`hipwear.newton.NewtonSolver.linearise`)."""

    local_jacobian: Callable[[], sp.csr_matrix]
    d_h: sp.csr_matrix
    fluid_pos: np.ndarray
    cav_pos: np.ndarray
    floor_pos: np.ndarray
    rows_red: np.ndarray
    cols_red: np.ndarray
    vals: FloatArray
    load_rows: FloatArray

    def for_row_updates(self) -> Linearisation:
        """Return what a row update reads of this linearisation: the assembled local Jacobian and dr/dH.

        The triplets and load rows (GMRES's products, :meth:`hipwear.newton.NewtonSolver._apply_jacobian`)
        are left out, so that a preconditioner kept across gait cycles and wear updates holds
        about half as much (:class:`SolveMemory`).
        """
        local = self.local_jacobian()
        empty = np.zeros(0, dtype=np.int64)
        return Linearisation(
            lambda: local,
            self.d_h,
            self.fluid_pos,
            self.cav_pos,
            self.floor_pos,
            empty,
            empty,
            np.zeros(0),
            np.zeros((3, 0)),
        )

    @property
    def nbytes(self) -> int:
        """Approximate memory held by the arrays (bytes); the local Jacobian where assembled."""
        total = sum(
            a.nbytes
            for a in (
                self.fluid_pos,
                self.cav_pos,
                self.floor_pos,
                self.rows_red,
                self.cols_red,
                self.vals,
                self.load_rows,
            )
        )
        mats = [self.d_h]
        if not self.rows_red.size:  # trimmed (for_row_updates): the local Jacobian is held
            mats.append(self.local_jacobian())
        for mat in mats:
            total += mat.data.nbytes + mat.indices.nbytes + mat.indptr.nbytes
        return int(total)


@dataclass
class KeptPreconditioner:
    """The preconditioner a Newton solve keeps, with what it was built at.

    ``window`` (flat indices) and ``kind`` (node kinds, reduced numbering) are those of its
    build; ``lin`` (the linearisation it was built from, trimmed to what a row update reads:
    :meth:`Linearisation.for_row_updates`) is None for the semi-system, whose rows are not
    replaced.  ``columns`` holds the solves M^-1 e_i of its row updates
    (:meth:`PreconditionerBuilder.row_updated`) and ``border_keep`` the column mask of their rows
    outside the window (True where a column is kept); the columns grow with the row updates (kept
    with it across cycles).
    """

    precond: Preconditioner
    window: np.ndarray
    kind: np.ndarray
    lin: Linearisation | None = None
    columns: dict[int, FloatArray] = field(default_factory=dict)
    border_keep: np.ndarray | None = None

    @property
    def nbytes(self) -> int:
        """Approximate memory held (bytes): factorisation, linearisation and row-update columns."""
        total = self.precond.nbytes + sum(c.nbytes for c in self.columns.values())
        total += self.window.nbytes + self.kind.nbytes
        if self.lin is not None:
            total += self.lin.nbytes
        return int(total)


class PreconditionerBuilder:
    """Builds the Newton equations' preconditioners of one :class:`~hipwear.steady_problem.SteadyProblem`.

    Reduced numbering throughout: the interior nodes (``prob.interior`` order), then X.
    """

    def __init__(self, prob: SteadyProblem) -> None:
        self.prob = prob
        n = prob.grid.n
        self.n = n
        self.interior = prob.interior
        self.idx_of = -np.ones(n * n, dtype=np.int64)
        self.idx_of[self.interior] = np.arange(self.interior.size)
        self._far: tuple[FloatArray, np.ndarray] | None = None
        self._influence32: np.ndarray | None = None

    def dense_elastic(self, rows_flat: np.ndarray, cols_flat: np.ndarray, single: bool = False) -> FloatArray:
        """Return Dbar[rows, cols] (dimensionless deformation at rows per unit P at cols).

        ``single``: in single precision (the kernel rounded to float32), for a Schur complement
        that is factorised in single precision anyway (:mod:`hipwear.schur`).
        """
        if single:
            if self._influence32 is None:
                self._influence32 = self.prob.influence.astype(np.float32)
            influence = self._influence32
        else:
            influence = self.prob.influence
        out = np.empty((rows_flat.size, cols_flat.size), dtype=influence.dtype)
        gather_influence(
            influence,
            self.n,
            np.ascontiguousarray(rows_flat, dtype=np.int64),
            np.ascontiguousarray(cols_flat, dtype=np.int64),
            out,
        )
        return out

    def row_updated(
        self,
        cached: KeptPreconditioner,
        lin: Linearisation,
        flips: np.ndarray,
        kind_now: np.ndarray,
        limit: int | None = None,
    ) -> RowUpdatedSolver | None:
        """Return the kept preconditioner with the rows of the nodes ``flips`` made current, or None.

        The rows of the dense-window preconditioner M (:class:`SchurPreconditioner`): a node
        outside the window has its local Jacobian row without the couplings to the window's
        non-cavitated nodes (the dropped border couplings); a window node has its whole local
        row plus its elastic row over the window columns (fluid: dr/dH times the deformation;
        floor: the deformation less the self-term the local row holds; cavitated: none).  The
        rows of the nodes that changed kind since the build are replaced by their rows at
        ``lin`` through the Woodbury identity (:mod:`hipwear.row_update`), at one solve with M
        per changed node.  None (rebuild) when more than ``limit`` nodes changed (default
        ``_ROW_UPDATE_MAX``; the caller passes ``_STORED_ROW_UPDATE_MAX`` for a preconditioner
        stored by an earlier cycle), or when the updated matrix is near singular.  In session 15,
        when each new column was a solve of its own, a window-proportional limit (window/25:
        5-11 nodes at 65, 20-38 at 129) for the preconditioners kept within a solve cost about
        the builds it saved at 129 nodes; with the columns solved in one batch the limit is
        128 (docs/performance-log.md, sessions 15 and 40).
        """
        precond, window, kind, built = cached.precond, cached.window, cached.kind, cached.lin
        if built is None:
            return None
        if flips.size > (_ROW_UPDATE_MAX if limit is None else limit):
            return None
        local, now = built.local_jacobian(), lin.local_jacobian()
        win_red = self.idx_of[window]
        if cached.border_keep is None:
            keep = np.ones(local.shape[1], dtype=bool)
            keep[win_red[kind[win_red] != CAVITATED]] = False
            cached.border_keep = keep
        in_window = np.zeros(local.shape[0], dtype=bool)
        in_window[win_red] = True
        in_window = in_window[flips]
        rows = np.flatnonzero(in_window)
        elastic = np.empty((rows.size, win_red.size))
        for a, row in enumerate(rows.tolist()):
            node = int(flips[row])
            elastic[a] = self._window_elastic_row(lin, node, window, int(kind_now[node]))
            elastic[a] -= self._window_elastic_row(built, node, window, int(kind[node]))
        # one compiled pass (scipy's sparse algebra for the same delta: about 1 ms per row update
        # at 65 nodes, session 30): the rows outside the window without their border couplings,
        # the window rows whole and with their elastic rows' change over the window columns
        indptr, indices, data = row_delta(
            now.indptr,
            now.indices,
            now.data,
            local.indptr,
            local.indices,
            local.data,
            np.ascontiguousarray(flips, dtype=np.int64),
            in_window,
            cached.border_keep,
            elastic,
            np.ascontiguousarray(win_red, dtype=np.int64),
        )
        delta = csr(data, indices, indptr, (flips.size, local.shape[1]))
        return row_update.row_updated(precond, flips, delta, cached.columns)

    def _window_elastic_row(self, lin: Linearisation, node: int, window: np.ndarray, kind: int) -> FloatArray:
        """Return a window node's elastic row in the dense-window preconditioner.

        ``node`` is a reduced index, of kind ``kind`` at the linearisation ``lin``; the row runs
        over the window columns (:meth:`dense_window`).
        """
        flat = int(self.interior[node])
        if kind == FLUID:
            a = int(np.searchsorted(lin.fluid_pos, node))
            # row a of dr/dH straight from the compressed rows (scipy's row indexing builds a
            # matrix: about 57 us per row under cProfile, 34000 rows in a 65-node run)
            d_h = lin.d_h
            part = slice(int(d_h.indptr[a]), int(d_h.indptr[a + 1]))
            dep = np.asarray(d_h.indices[part], dtype=np.int64)
            return np.asarray(d_h.data[part] @ self.dense_elastic(dep, window))
        if kind == FLOOR:
            out = self.dense_elastic(np.array([flat], dtype=np.int64), window)[0]
            out[np.searchsorted(window, flat)] -= self.prob.d00
            return out
        return np.zeros(window.size)

    def semi_system(self, lin: Linearisation, kind: np.ndarray) -> SchurPreconditioner:
        """Return the exact solve of the local Jacobian plus the elastic self-term (semi-system).

        The film change at a node per unit pressure there, D00, goes into every dr/dH entry:
        dr_i/dP_j += D00 dr_i/dH_j (the semi-system of Hu & Zhu 2000, model.md 11 item 1, in a
        sparse LU over all nodes instead of line relaxation).  The elastic coupling between
        different nodes is left to GMRES; no dense block, so the cost grows with the node count,
        not with the contact area squared.
        """
        prob = self.prob
        dh = lin.d_h.tocoo()
        cols = self.idx_of[dh.col]
        keep = cols >= 0  # boundary columns carry P = 0
        size = self.interior.size + 3
        self_term = sp.csr_matrix(
            (prob.d00 * dh.data[keep], (lin.fluid_pos[dh.row[keep]], cols[keep])), shape=(size, size)
        )
        return SchurPreconditioner(
            (lin.local_jacobian() + self_term).tocsr(),
            np.zeros(0, dtype=np.int64),
            np.zeros(0, dtype=bool),
            np.zeros((0, 0)),
            np.flatnonzero(kind == CAVITATED),
            self.interior.size,
            exact_border=False,
            far_single=True,
        )

    def dense_window(self, lin: Linearisation, kind: np.ndarray, window: np.ndarray) -> SchurPreconditioner:
        """Return the exact solve of the local Jacobian plus the dense elastic block of the window."""
        prob = self.prob
        d_h, fluid_pos = lin.d_h, lin.fluid_pos
        win_red = self.idx_of[window]
        win_kind = kind[win_red]
        cav = win_kind == CAVITATED
        # rows of the non-cavitated window nodes (fluid: dr/dH times the deformation; floor: H)
        active_kind = win_kind[~cav]
        # columns: the non-cavitated window nodes, then the cavitated ones (``dense_split``);
        # every row is written below (fluid or floor)
        columns = np.concatenate([window[~cav], window[cav]])
        wf = active_kind == FLUID
        wfl = active_kind == FLOOR
        # the block of a Schur complement factorised in single precision is computed in single
        # precision (session 17: a 1482-node window at 129 nodes in 13-17 against 23-25 ms; the
        # main thread waited for it)
        single = SchurPreconditioner.factorised_in_single(active_kind.size)
        dh_dep = dep = rows_wf = None
        if np.any(wf):
            # dr/dH of the window's fluid rows on the nodes they depend on (d_h[rows][:, dep])
            dep, ptr, idx, val = compact_rows(
                d_h.indptr, d_h.indices, d_h.data, np.searchsorted(fluid_pos, win_red[~cav][wf]), d_h.shape[1]
            )
            dh_dep = csr(val.astype(np.float32) if single else val, idx, ptr, (ptr.size - 1, dep.size))
            rows_wf = np.flatnonzero(wf)

        # the block in two arrays, the non-cavitated columns and the cavitated ones: the first is the
        # Schur complement's window block itself (factorised in place, no copy: at 129 nodes its
        # fresh copy cost 11 ms of a 125 ms build in a wear run, page faults included; session 39)
        n_act = active_kind.size
        dense = _split_block(n_act, n_act, win_red.size - n_act, np.float32 if single else float)

        def put(rows: np.ndarray, first: int, blk: FloatArray) -> None:
            # columns first .. first + blk.shape[1] of the block (in ``columns`` order)
            last = first + blk.shape[1]
            if first < n_act:
                dense[0][rows, first : min(last, n_act)] = blk[:, : n_act - first]
            if last > n_act:
                dense[1][rows, max(first, n_act) - n_act : last - n_act] = blk[:, max(n_act - first, 0) :]

        def fluid_columns(first: int) -> None:
            if dh_dep is not None and dep is not None and rows_wf is not None:
                block = columns[first : first + _DENSE_BLOCK]
                put(rows_wf, first, dh_dep @ self.dense_elastic(dep, block, single))

        def floor_rows() -> None:
            blk = self.dense_elastic(window[~cav][wfl], columns)
            blk[np.arange(blk.shape[0]), np.flatnonzero(wfl)] -= prob.d00  # own column: same order
            put(wfl, 0, blk)

        # the dense block in column blocks on the helper thread while the sparse part is factorised
        # here; the blocks it has not started when that is done are computed here (each writes its
        # own columns of the fluid rows, or the floor rows: the same array either way)
        tasks: list[Callable[[], None]] = []
        if dh_dep is not None:
            tasks += [partial(fluid_columns, first) for first in range(0, window.size, _DENSE_BLOCK)]
        if np.any(wfl):
            tasks.append(floor_rows)
        dense_future = start_shared(tasks, dense)
        return SchurPreconditioner(
            lin.local_jacobian(),
            win_red,
            cav,
            dense_future,
            np.flatnonzero(kind == CAVITATED),
            self.interior.size,
            exact_border=False,  # GMRES on the merit-scaled rows restores them in ~0.1 iterations
            far_field=self._far_field(kind, win_red),
            dense_split=True,
        )

    def _far_field(self, kind: np.ndarray, win_red: np.ndarray) -> tuple[FloatArray, np.ndarray] | None:
        """Return (row scale, elimination rank) of the reduced nodes for the far-field Cholesky.

        Outside the window the local Jacobian keeps dr/dP alone, -diag(sin theta) times a
        symmetric positive definite matrix on fluid rows (:mod:`hipwear.cholesky`); a floor row
        there (H - H0: diagonal only) would break the symmetry, so then None (sparse LU).
        """
        outside = np.ones(self.interior.size, dtype=bool)
        outside[win_red] = False
        if np.any(kind[outside] == FLOOR):
            return None
        if self._far is None:
            rank = grid_elimination_rank(self.n - 2, self.n - 2)  # interior nodes in reduced order
            self._far = (self.prob.operator.poiseuille_row_scale[self.interior // self.n], rank)
        return self._far


def _split_block(rows: int, left: int, right: int, dtype: Any) -> tuple[FloatArray, FloatArray]:
    """Return two C-ordered blocks (rows, left) and (rows, right) in one allocation (uninitialised)."""
    buffer = np.empty(rows * (left + right), dtype=dtype)
    return buffer[: rows * left].reshape(rows, left), buffer[rows * left :].reshape(rows, right)
