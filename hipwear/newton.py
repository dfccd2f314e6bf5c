"""Damped semismooth Newton for the steady (or one-time-step) EHL system (model.md 3.2, 4, 11).

The system is :mod:`hipwear.steady_problem`'s: min(P, (H - H0)/D00, -sigma r) = 0 node by node,
closed by the 3-D load balance for X.  Each Newton direction is solved by right-preconditioned
GMRES (:mod:`hipwear.krylov`) on the exact Jacobian (the elastic part applied by FFT, rows scaled
as the merit scales them), preconditioned by the exact Jacobian restricted to a contact window
(dense elastic block) and to its local part elsewhere (:mod:`hipwear.preconditioners`); where
the window exceeds ``_DENSE_WINDOW_MAX`` nodes (257 and 513 nodes at 3 kN) by the semi-system
instead.  This replaces the point relaxation that stalls in the stiff hip regime (moving-load
parameter M ~ 700-900, model.md 11 item 1).  A preconditioner is kept while GMRES stays fast,
row-updated where a few nodes changed kind, and stored across gait cycles by a
:class:`~hipwear.preconditioners.SolveMemory`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ._kernels.assembly import eccentricity_columns, jacobian_product
from ._kernels.assembly import local_jacobian_csr as assemble_local_jacobian
from ._kernels.elastic import add_point_deformations
from ._sparse import csr
from .errors import ConvergenceError
from .grid import FloatArray
from .krylov import gmres
from .preconditioners import (
    _STORED_ROW_UPDATE_MAX,
    KeptPreconditioner,
    Linearisation,
    Preconditioner,
    PreconditionerBuilder,
)
from .steady_problem import (
    CAVITATED,
    FLOOR,
    FLUID,
    SteadyProblem,
    hamrock_dowson_central,
    hertz_start_deformed,
    node_kinds,
    row_scaling,
)

__all__ = [
    "Iterate",
    "NewtonSolver",
    "contact_window",
    "damped_newton",
    "dilate",
    "gmres_forcing",
    "trial_film",
]

log = logging.getLogger(__name__)

_DENSE_WINDOW_MAX = 3000  # larger windows use the semi-system preconditioner (no dense block)
_MAX_FILM_CHANGE = 0.5  # largest relative film change of one Newton step
# a line-search trial's film by direct sums up to this many projected nodes (else an FFT): one
# node costs n^2 multiply-adds, 2.4 us at 65 nodes, where a deformation FFT takes 0.29 ms
_DIRECT_CLIP_MAX = 32

_GMRES_RTOL = 1e-3  # relative tolerance of a Newton direction's GMRES (see gmres_forcing) ...
_GMRES_RTOL_MAX = 0.1  # ... and its loosest value near the solution
_GMRES_REBUILD = 30  # rebuild the preconditioner when GMRES needed more iterations than this
_KIND_CHANGES = 200  # ... or when more than window/_KIND_CHANGES nodes changed kind

# a stored preconditioner (previous cycle or update) is dropped after more GMRES iterations, and
# GMRES (restart length, restart cycles) a kept dense-window preconditioner gets before it is rebuilt
# (the semi-system one, which needs 16-21 iterations even when fresh, gets _GMRES_REBUILD): a fresh
# dense-window build needs 1.3-1.9 iterations on average, a stale one that fails runs the whole
# budget first.  Measured, Head 28, wear update 2 (session 18, before the row updates of kind
# changes): at 129 nodes 42 of 383 directions started from a stored preconditioner that failed,
# after 31-34 iterations each, so the budget became 10 and the drop threshold 5.  With the row
# updates (sessions 27-29) a stored preconditioner stays good for longer, and each one dropped is
# rebuilt (40-60 ms at 129 nodes, a GMRES iteration about 1 ms).  Session 30, 8 late 129-node
# updates resumed at 15 MC, alternating: (5, (10, 1)) 21.7-23.2 s, (10, (10, 1)) 20.6-21.1 s,
# (15, (15, 1)) 19.7-20.2 s, (30, (30, 1)) 18.4-18.8 s, (45, (45, 1)) 18.4-18.7 s; 65 nodes, 24
# late updates, 7.16 and 7.19 s against 7.25 and 7.28 s; early updates unchanged at both grids.
# Full 15 MC runs: 129 nodes 437.5 against 450.2 s (updates 91-150 149.7 against 164.4 s), 65
# nodes unchanged (updates 29-150 in process 46.3 and 45.1 s against 46.3 and 46.0 s)
_STORED_REBUILD = 30
_STALE_DENSE = (30, 1)

# the dense window covers nodes with p above this share of p_max ... (session 12: 3e-2 instead
# of 1e-2; a 129-node wear update 29.9 against 37.5 s, as many GMRES iterations: the window's
# dense LU grows with its size cubed; at 65 nodes the same time, 1 MC in 43.7 s with either)
_WINDOW_PRESSURE = 3e-2
# ... dilated by _WINDOW_MARGIN nodes up to _WINDOW_MARGIN_GRID nodes, by n // _WINDOW_MARGIN_DIV
# above.  Session 25, Head 28, in-process pairs of wear updates: at 129 nodes a margin of 1
# against the former 4 took 11.5 against 14.5 s per early (two-pass) update (updates 2-9) and
# 12.5 against 14.8 s (margin 2) per late one (at 15 MC; margin 2 against 4: 17.2 against 19.1 s);
# at 65 nodes against the former 2: 1.41 against 1.52 s late, 1.81 against 1.89 s early (within
# the machine's noise).  A margin of 0 at 129: 12.6 against 13.2 s, with 17 % more work units.
_WINDOW_MARGIN = 1
_WINDOW_MARGIN_GRID = 129
_WINDOW_MARGIN_DIV = 32


@dataclass
class Iterate:
    """One Newton iterate: (P, X), its film, Reynolds residual, node kinds, phi values and merit."""

    pressure: FloatArray
    ecc: FloatArray
    film: FloatArray
    residual: FloatArray
    phi: FloatArray
    kind: np.ndarray
    load_err: FloatArray
    merit: float


class NewtonSolver:
    """Damped semismooth Newton with a Schur-preconditioned GMRES inner solve."""

    def __init__(self, prob: SteadyProblem) -> None:
        self.prob = prob
        self.work = 0
        n = prob.grid.n
        self.n = n
        self.interior = prob.interior
        self.builder = PreconditionerBuilder(prob)
        self.idx_of = self.builder.idx_of
        memory, key = prob.memory, prob.memory_key
        self._memory = memory if memory is not None and key is not None else None
        self._key = key
        # the preconditioner the same step stored in an earlier cycle (see _preconditioner)
        self._cache: KeptPreconditioner | None = (
            None if self._memory is None else self._memory.preconditioner(key)
        )
        self._stored = self._cache is not None  # the cache is the memory's (until a rebuild)
        self.gmres_iterations = 0
        self.rebuilds = 0
        # the film change dH of the last Newton direction (n, n), from GMRES (None: not known)
        self.film_change: FloatArray | None = None
        self.history: list[float] = []
        self._reference: float | None = None

    # -- evaluation ---------------------------------------------------------------
    def evaluate(
        self, pressure: FloatArray, ecc: FloatArray, sigma: FloatArray, film: FloatArray | None = None
    ) -> Iterate:
        """Return the iterate at (P, X): film, Reynolds residual, active sets and merit.

        ``film`` is H(P, X) when the caller has it already (saves one FFT deformation).
        """
        prob = self.prob
        if film is None:
            film = prob.film(pressure, ecc)
        res = prob.operator.residual(pressure, film, prob.film_old)
        if prob.reynolds_rhs is not None:
            res -= prob.reynolds_rhs
        self.work += 1
        return self._score(pressure, ecc, film, res, sigma)

    def rescore(self, it: Iterate, sigma: FloatArray) -> Iterate:
        """Return ``it`` with its active sets and merit for a new row scaling (film and residual reused)."""
        return self._score(it.pressure, it.ecc, it.film, it.residual, sigma)

    def _score(
        self, pressure: FloatArray, ecc: FloatArray, film: FloatArray, res: FloatArray, sigma: FloatArray
    ) -> Iterate:
        prob = self.prob
        kind_mapped, phi = node_kinds(prob, pressure, film, res, sigma)
        load_err = (prob.load_of(pressure) - prob.w_target) / np.linalg.norm(prob.w_target)
        pscale = self.pressure_scale
        merit = math.sqrt(float(np.sum((phi / pscale) ** 2)) + float(np.sum(load_err**2)))
        return Iterate(pressure, ecc, film, res, phi, kind_mapped, load_err, merit)

    # -- linear algebra ----------------------------------------------------------

    def linearise(self, it: Iterate) -> Linearisation:
        """Return the Jacobian of the semismooth system at ``it`` in reduced numbering.

        Columns: the interior nodes (0..m-1), then X (m..m+2); rows alike (node rows by kind:
        Reynolds, P or H - H0; then the three load rows).  The local part is kept as triplets
        (assembled only when a preconditioner is built); the elastic part is d_h times the FFT
        deformation.
        """
        prob = self.prob
        m = self.interior.size
        kind = it.kind
        fluid_pos = np.flatnonzero(kind == FLUID)
        # dr/dP in the reduced numbering (interior nodes 0..m-1, then X: m..m+2), boundary columns
        # dropped; row r of the fluid rows is reduced row fluid_pos[r]
        (rows_red, cols_red, vals), d_h = prob.operator.jacobian_reduced(
            it.pressure, it.film, self.interior[fluid_pos], self.idx_of, fluid_pos
        )
        # dr/dX = dr/dH * (-r_hat), (n_fluid, 3): -(d_h @ prob.rigid_shape) to the bit
        drdx = np.empty((d_h.shape[0], 3))
        eccentricity_columns(d_h.indptr, d_h.indices, d_h.data, prob.rigid_shape, drdx)
        cav_pos = np.flatnonzero(kind == CAVITATED)
        floor_pos = np.flatnonzero(kind == FLOOR)
        lr = prob.interior_load_rows / np.linalg.norm(prob.w_target)

        assembled: list[sp.csr_matrix] = []
        interior = self.interior  # the closure must not hold the solver: the kept preconditioner
        # holds this linearisation, and a cycle solver -> preconditioner -> closure -> solver would
        # keep every step's factorisations alive until Python's cyclic collector ran
        # (docs/performance-log.md, session 17)

        def local_jacobian() -> sp.csr_matrix:
            # assembled only when a preconditioner is built or updated (once): GMRES applies the
            # triplets
            if assembled:
                return assembled[0]
            indptr, indices, data = assemble_local_jacobian(
                m,
                fluid_pos,
                rows_red,
                cols_red,
                vals,
                np.ascontiguousarray(drdx),
                cav_pos,
                floor_pos,
                float(prob.d00),
                np.ascontiguousarray(prob.rigid_shape[interior[floor_pos]]),
                np.ascontiguousarray(lr),
            )
            assembled.append(csr(data, indices, indptr, (m + 3, m + 3)))
            return assembled[0]

        return Linearisation(local_jacobian, d_h, fluid_pos, cav_pos, floor_pos, rows_red, cols_red, vals, lr)

    def newton_direction(
        self, it: Iterate, window: np.ndarray, rtol: float, sigma: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Solve J [dP; dX] = -Phi-system for the Newton direction; returns (dP full grid, dX).

        GMRES runs on the rows scaled as the merit scales them (``sigma`` on the Reynolds rows,
        1/D00 on the floor rows, 1/pressure_scale on all node rows), so its relative tolerance
        bounds the linearised merit: the inexact direction is then a descent direction of the
        merit the line search tests.  Unscaled, the far-field rows (large h^3, small sigma)
        dominate the GMRES norm and a direction accurate to ``rtol`` there can raise the merit
        in the contact (observed as a stalled line search at 129 nodes).
        """
        prob = self.prob
        n2 = self.n * self.n
        m = self.interior.size
        lin = self.linearise(it)
        fluid_pos, floor_pos = lin.fluid_pos, lin.floor_pos

        rebuilds = self.rebuilds
        precond = self._preconditioner(lin, it, window)
        kept = self.rebuilds == rebuilds
        # row scaling of the merit (see the docstring)
        scale = np.ones(m + 3)
        scale[:m] = 1.0 / self.pressure_scale
        scale[fluid_pos] *= sigma[fluid_pos]
        scale[floor_pos] /= prob.d00
        rhs = -scale * np.concatenate([self.row_residual(it), it.load_err])

        last_change: list[FloatArray] = []  # the film change of the latest matvec's vector

        def matvec(v: FloatArray) -> FloatArray:
            self.work += 1
            return scale * self._apply_jacobian(lin, v, last_change)

        def apply_precond(b: FloatArray) -> FloatArray:
            return precond.solve(b / scale)

        def run_gmres(restart: int, maxiter: int) -> tuple[FloatArray, int]:
            out = gmres(
                matvec,
                apply_precond,
                rhs,
                rtol=rtol,
                restart=restart,
                maxiter=maxiter,
                image=lambda: last_change[0],
            )
            count[0] += out.iterations
            if not np.all(np.isfinite(out.x)):
                raise ConvergenceError("GMRES failed: non-finite Newton direction")
            film_change[0] = out.image
            return out.x, 0 if out.converged else 1

        count = [0]
        film_change: list[FloatArray | None] = [None]
        if kept:
            # a kept (stale) preconditioner gets a short budget; past it, a fresh one is cheaper
            # than the long GMRES a stale one can need (measured at 257 nodes: 133-160 iterations)
            if window.size > _DENSE_WINDOW_MAX:  # the semi-system: restarts check the true residual
                sol, info = run_gmres(_GMRES_REBUILD // 3, 3)
            else:
                sol, info = run_gmres(*_STALE_DENSE)
            if info > 0:
                self._cache = None
                if self._memory is not None:
                    self._memory.discard(self._key)
                precond = self._preconditioner(lin, it, window)
                sol, info = run_gmres(40, 4)
        else:
            sol, info = run_gmres(40, 4)
        self.gmres_iterations = count[0]
        if self._memory is not None and self._stored and count[0] > _STORED_REBUILD:
            # stale (built at another iterate or before the state moved): the next Newton
            # iteration, or else the same step of the next cycle, builds and stores a fresh one
            self._memory.discard(self._key)
        dp = np.zeros(n2)
        dp[self.interior] = sol[:m]
        change = film_change[0]
        self.film_change = None if change is None else change.reshape(self.n, self.n)
        return dp.reshape(self.n, self.n), sol[m:]

    def _preconditioner(self, lin: Linearisation, it: Iterate, window: np.ndarray) -> Preconditioner:
        """Return the Schur preconditioner, rebuilt only when the active set or window moved.

        ``lin.local_jacobian()`` assembles the local (sparse) part of the Jacobian, reduced
        numbering; called only for a rebuild or a row update.

        A stale preconditioner only costs GMRES iterations (the Jacobian itself is always exact),
        so it is kept while GMRES converged quickly last time and the window is unchanged; where
        nodes changed kind since its build (beyond ``window.size // _KIND_CHANGES``), their rows
        are replaced (``PreconditionerBuilder.row_updated``) or, for more than
        ``hipwear.preconditioners._ROW_UPDATE_MAX`` of them (``_STORED_ROW_UPDATE_MAX`` for a
        stored one), it is rebuilt.
        One stored by the same step of an earlier cycle (:class:`SolveMemory`, with the window,
        kinds and linearisation of its build) is used, its rows replaced alike, whatever the
        window is now, while GMRES needs at most ``_STORED_REBUILD`` iterations
        (:meth:`newton_direction` drops it from the memory otherwise).  Without the row updates
        (session 26) a preconditioner of the update before needed 3-12 GMRES iterations at about
        a third of a late 65-node update's steps, about one per node that changed kind since
        (1-18 nodes: the cavitation boundary and the floor move with the wear); with them a
        late update rebuilds 2-20 of its 100 (session 27).
        """
        cached = self._cache
        if cached is not None:
            if self._stored:  # built in an earlier cycle: its window may differ by a few nodes
                usable = self.gmres_iterations <= _STORED_REBUILD
            else:
                usable = self.gmres_iterations <= _GMRES_REBUILD and np.array_equal(cached.window, window)
            if usable:
                if self._stored and cached.lin is None:
                    return cached.precond  # a stored semi-system: no rows to replace
                flips = np.flatnonzero(cached.kind != it.kind)
                if flips.size <= max(1, cached.window.size // _KIND_CHANGES):
                    return cached.precond
                limit = _STORED_ROW_UPDATE_MAX if self._stored else None
                updated = self.builder.row_updated(cached, lin, flips, it.kind, limit)
                if updated is not None:
                    if self._memory is not None:
                        # its size now (the row update's columns are kept with it)
                        self._memory.store_preconditioner(self._key, cached)
                    return updated
        kept_lin = None  # the rows a row update replaces: the dense-window preconditioner's only
        if window.size > _DENSE_WINDOW_MAX:
            precond = self.builder.semi_system(lin, it.kind)
        else:
            precond = self.builder.dense_window(lin, it.kind, window)
            kept_lin = lin.for_row_updates()
        self._cache = KeptPreconditioner(precond, window.copy(), it.kind.copy(), kept_lin)
        self._stored = False
        self.rebuilds += 1
        if self._memory is not None:
            self._memory.store_preconditioner(self._key, self._cache)
        return precond

    def _apply_jacobian(
        self, lin: Linearisation, v: FloatArray, film_change: list[FloatArray] | None = None
    ) -> FloatArray:
        """Return J v (unscaled rows) for the Jacobian ``lin``: the triplets plus d_h times the FFT.

        ``film_change``, when given, receives (as its only item) the film change dH of v, the
        full grid flattened: the deformation of its dP minus r_hat . dX.
        """
        prob = self.prob
        m = self.interior.size
        dp_full = np.zeros(self.n * self.n)
        dp_full[self.interior] = v[:m]
        dx = v[m:]
        dh = prob.deformation(dp_full.reshape(self.n, self.n)).ravel() - prob.rigid_shape @ dx
        if film_change is not None:
            film_change[:] = [dh]
        out = np.empty(m + 3)
        d_h = lin.d_h
        jacobian_product(
            v,
            dh,
            lin.rows_red,
            lin.cols_red,
            lin.vals,
            d_h.indptr,
            d_h.indices,
            d_h.data,
            lin.fluid_pos,
            lin.cav_pos,
            lin.floor_pos,
            self.interior[lin.floor_pos],
            out,
        )
        out[m:] = lin.load_rows @ v[:m]
        return out

    def reference_merit(self) -> float:
        """Return the scaled residual of the cold (Hertzian) start at full speed: the scale of ``tol``.

        Convergence is measured against this fixed scale, not against each solve's own start, so
        a warm start that begins converged stops at once and the reported reduction is always
        "from a cold start" (issue 2, acceptance 5).  With a :class:`SolveMemory`, the scale
        computed in the first cycle serves the same step of the later cycles (same load, angular
        velocity and time step; only the squeeze term's previous film differs, by the
        cycle-to-cycle change), and the later wear updates of a preconditioner lineage whose
        memory is kept (their wear gap differs by a few updates' wear; :class:`SolveMemory`).
        """
        if self._reference is None and self._memory is not None:
            self._reference = self._memory.reference(self._key)
        if self._reference is None:
            prob = self.prob
            factor = prob.operator.wedge_factor
            prob.operator.wedge_factor = 1.0
            try:
                h_target = max(
                    hamrock_dowson_central(prob) / prob.clearance, 2.0 * prob.h0 if prob.floor else 0.0
                )
                pressure, ecc, deformation = hertz_start_deformed(prob, h_target)
                film = prob.film(pressure, ecc, deformation)
                sigma = row_scaling(prob, pressure, film)
                self._reference = self.evaluate(pressure, ecc, sigma, film=film).merit
            finally:
                prob.operator.wedge_factor = factor
            if self._memory is not None:
                self._memory.store_reference(self._key, self._reference)
        return self._reference

    def row_residual(self, it: Iterate) -> FloatArray:
        """Return the residual of each interior row's active equation (r, P or H - H0)."""
        flat_p = it.pressure.ravel()[self.interior]
        out = it.residual.ravel()[self.interior].copy()
        cav = it.kind == CAVITATED
        out[cav] = flat_p[cav]
        flo = it.kind == FLOOR
        out[flo] = it.film.ravel()[self.interior[flo]] - self.prob.h0
        return out

    @property
    def pressure_scale(self) -> float:
        """Return the pressure scale of the merit (dimensionless: |W| / (2 pi) times 10)."""
        prob = self.prob
        return float(np.linalg.norm(prob.w_target) / (2 * np.pi) * 10.0)


def contact_window(prob: SteadyProblem, it: Iterate, interior_mask: np.ndarray) -> np.ndarray:
    """Return flat indices of the dense-elastic window: the pressurised contact, dilated."""
    n = prob.grid.n
    p = it.pressure
    core = p > _WINDOW_PRESSURE * float(p.max()) if p.max() > 0 else np.zeros_like(p, dtype=bool)
    core |= it.film < 4.0 * prob.h0 if prob.floor else False
    margin = _WINDOW_MARGIN if n <= _WINDOW_MARGIN_GRID else n // _WINDOW_MARGIN_DIV
    win = dilate(core, margin) & interior_mask
    return np.flatnonzero(win.ravel())


def dilate(mask: np.ndarray, steps: int) -> np.ndarray:
    """Return ``mask`` grown by ``steps`` grid lines in the four axis directions (a diamond).

    ``scipy.ndimage.binary_dilation(mask, iterations=steps)`` with its default cross, by array
    shifts (0.016 ms against 0.058 ms at 65 nodes, 0.043 against 0.22 ms at 129; the same
    result, unit-tested).
    """
    out = np.array(mask, dtype=bool)
    for _ in range(steps):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def damped_newton(
    prob: SteadyProblem,
    pressure: FloatArray,
    ecc: FloatArray,
    *,
    tol: float,
    load_tol: float,
    max_iter: int,
    solver: NewtonSolver,
) -> tuple[Iterate, bool, float, int]:
    """Run damped semismooth Newton from (pressure, ecc); return (iterate, converged, merit0, iterations)."""
    n = prob.grid.n
    interior_mask = np.zeros((n, n), dtype=bool)
    interior_mask[1:-1, 1:-1] = True
    film = prob.film(pressure, ecc)
    sigma = row_scaling(prob, pressure, film)
    it = solver.evaluate(pressure, ecc, sigma, film=film)
    merit0 = it.merit
    solver.history = [1.0]
    target = tol * solver.reference_merit()  # the merit convergence asks for (a fixed scale)
    if _converged(it, target, load_tol):
        return it, True, merit0, 0  # a warm start that meets the tolerances is the solution
    window = contact_window(prob, it, interior_mask)
    in_window = np.zeros(n * n, dtype=bool)
    in_window[window] = True
    for k in range(1, max_iter + 1):
        # the window only grows (a moving window would force preconditioner rebuilds); at k = 1
        # the iterate is the one the window was taken from
        if k > 1:
            core = contact_window(prob, it, interior_mask)
            if not np.all(in_window[core]):
                window = np.union1d(window, core)
                in_window[window] = True
        rtol = gmres_forcing(it.merit, target)
        dp, dx = solver.newton_direction(it, window, rtol=rtol, sigma=sigma)
        dfilm = solver.film_change  # the film change of (dp, dx), from GMRES's vectors
        if dfilm is None:
            dfilm = prob.deformation(dp) - (prob.rigid_shape @ dx).reshape(n, n)
        # trust region: the linearised film change may not exceed half the film anywhere, so a
        # step cannot jump past the floor onto the fully floored branch (a spurious solution)
        dh = dfilm[1:-1, 1:-1]
        rel = float(np.max(np.abs(dh) / np.maximum(it.film[1:-1, 1:-1], prob.h0 if prob.floor else 1e-12)))
        alpha = min(1.0, _MAX_FILM_CHANGE / rel) if rel > 0 else 1.0
        best = None
        for _ in range(12):
            raw = it.pressure + alpha * dp
            p_new = np.maximum(raw, 0.0)
            x_new = it.ecc + alpha * dx
            film_new = trial_film(prob, it.film, alpha, dfilm, raw, p_new, x_new)
            trial = solver.evaluate(p_new, x_new, sigma, film=film_new)
            film_ok = prob.floor or float(trial.film[1:-1, 1:-1].min()) > 0.0
            if film_ok and trial.merit < (1.0 - 1e-4 * alpha) * it.merit:
                best = trial
                break
            if film_ok and (best is None or trial.merit < best.merit):
                best = trial
            alpha *= 0.5
        if best is None:
            return it, False, merit0, k
        it = best
        sigma = row_scaling(prob, it.pressure, it.film)
        it = solver.rescore(it, sigma)
        solver.history.append(it.merit / merit0)
        log.debug(
            "newton %d alpha %.3g merit %.3e load %.2e",
            k,
            alpha,
            it.merit / merit0,
            float(np.abs(it.load_err).max()),
        )
        if _converged(it, target, load_tol):
            return it, True, merit0, k
    return it, False, merit0, max_iter


def _converged(it: Iterate, target: float, load_tol: float) -> bool:
    """Whether ``it`` meets the merit ``target`` (tol times the reference merit) and the load tolerance."""
    return it.merit <= target and float(np.linalg.norm(it.load_err)) <= load_tol


def trial_film(
    prob: SteadyProblem,
    film: FloatArray,
    alpha: float,
    change: FloatArray,
    raw: FloatArray,
    pressure: FloatArray,
    ecc: FloatArray,
) -> FloatArray:
    """Return H(P', X') of a line-search trial P' = max(P + alpha dP, 0), X' = X + alpha dX, from H(P, X).

    H is linear in (P, X) (model.md section 2), so H' = H + alpha dH + D (P' - P - alpha dP),
    ``change`` the film change dH of the direction and ``raw`` P + alpha dP: the projection's
    correction P' - raw is zero but at the few nodes where raw < 0 (90 % of the trials at most
    13 nodes, Head 28, 65 nodes, a wear update), and their deformation is summed directly
    (:func:`hipwear._kernels.elastic.add_point_deformations`) instead of one FFT of the whole
    field.  Above ``_DIRECT_CLIP_MAX`` such nodes, the film is recomputed by FFT.  Equal to
    ``prob.film(pressure, ecc)`` up to rounding.
    """
    clipped = np.flatnonzero(raw.ravel() < 0.0)
    if clipped.size > _DIRECT_CLIP_MAX:
        return prob.film(pressure, ecc)
    out = film + alpha * change
    if clipped.size:
        add_point_deformations(prob.influence, prob.grid.n, clipped, -raw.ravel()[clipped], out)
    return out


def gmres_forcing(merit: float, target: float) -> float:
    """Return the GMRES relative tolerance of a Newton direction (an inexact-Newton forcing term).

    GMRES runs on the rows the merit scales, so a direction solved to relative residual eta
    lowers the linearised merit to eta times the current one.  ``_GMRES_RTOL`` (1e-3) far from
    the solution; near it, half of what still takes the merit below ``target`` (the convergence
    test's ``tol`` times the reference merit), at most ``_GMRES_RTOL_MAX`` (0.1): the last
    direction of a step is not solved 10-1000 times more accurately than its test needs.
    Measured, Head 28, 65 nodes, wear updates 2-3, two alternating runs each: the same Newton
    iterations, 6.4-7.0 s per update against 7.0-7.2 s; steady cold starts (129 Newton, 257
    Newton and multigrid) the same within the machine's noise, 2 fewer work units.
    """
    if not (merit > 0.0 and target > 0.0):
        return _GMRES_RTOL
    return min(_GMRES_RTOL_MAX, max(_GMRES_RTOL, 0.5 * target / merit))
