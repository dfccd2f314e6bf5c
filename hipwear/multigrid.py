"""FAS multigrid for the steady EHL problem of the ball-in-socket joint (model.md 11, issue 2).

Full approximation scheme (Brandt 1977; Venner & Lubrecht 2000) on the cup grids n, (n-1)/2+1,
... down to ``COARSEST`` nodes, V-cycles:

* **Smoother** (:mod:`hipwear._kernels.relax`): projected Gauss-Seidel on the semi-system (the
  Reynolds residual's derivative includes the elastic film change of the node's own pressure),
  under-relaxed where the wedge-elastic term outweighs the Poiseuille term (model.md 11 item 1),
  with the floor and cavitation as projections; 2 + 2 sweeps per grid, alternating in theta; the
  film is recomputed by FFT before every sweep; then extra sweeps over a band of the cavitation
  boundary, where the pressure drops from a third of p_max to 0 within one cell and the error the
  coarse grid cannot represent sits; on the finest grid, an exact solve that puts the
  boundary-film nodes back on the floor (:meth:`_Level.floor_projection`).
* **Coarse problem**: the coarser grid's own operator and elastic kernel, right-hand side
  f_c = r_c(I P) + R d (I injection, R full weighting, d the defect of the Reynolds rows of the
  *fluid* nodes only: cavitated and boundary-film nodes carry no Reynolds defect); the film of the
  coarse grid at I P is made equal to the injected fine film by a fixed film offset (the FAS
  correction of the film equation: the nm film is the small difference of um terms that differ
  between the grids' kernels), and the load target is W_c(I P) + (W - W_f(P)).
  The node kinds (fluid, cavitated, floor) that decide which rows carry a defect are those of the
  merit (:func:`hipwear.steady_problem.node_kinds`): the argmin of P, (H - h0)/D00 and
  -sigma (r - f).  With a tolerance test on the film instead, a floor node whose film sits a
  little above h0 after a sweep passes its (large) Reynolds residual to the coarse grid, and the
  cycle stalls near 1e-3 (measured at 129).
* **Coarsest grid**: one iteration per cycle of the semismooth Newton solver of
  :mod:`hipwear.newton` on the FAS problem (the load balance and the eccentricity X included): X is
  moved only there, as in Venner's force-balance treatment, and the fine grids take its value.
* **Correction**: P += bilinear prolongation of (P_c - I P), projected to P >= 0.
* **Second-order wedge** (``Numerics.wedge_scheme``, finest grid only, model.md 3.3): by defect
  correction.  The smoother, the defect and the coarse grids use the first-order wedge; before
  every smoothing step the finest grid's right-hand side is set to r_1(P) - r_2(P), so the
  cycles converge to the second-order solution (Venner & Lubrecht 2000).  Gauss-Seidel on the
  second-order faces themselves diverged in the contact (to inf in the first cycle at 257
  nodes, limited scheme).  The outer defect-correction iteration sets the factor: about 0.5 per
  cycle (257 nodes: 20 cycles against 11 for the first-order wedge).

Convergence is measured by the merit of the Newton solver (scaled complementarity residual and
load error, over the cold-start residual), so the two solvers stop on the same criterion.

Units: dimensionless inside (model.md section 5), as :class:`hipwear.steady_problem.SteadyProblem`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation

from ._kernels import relax as kern
from ._kernels.elastic import gather_influence
from ._parallel import run_pair
from .errors import InvalidParameterError
from .grid import FloatArray
from .newton import NewtonSolver, damped_newton
from .reynolds import ReynoldsOperator
from .steady_problem import FLOOR, FLUID, SteadyProblem, node_kinds, row_scaling

__all__ = ["COARSEST", "FASMultigrid", "MultigridOutcome", "prolong_bilinear", "restrict_full_weighting"]

log = logging.getLogger(__name__)

COARSEST = 65  # the coarsest grid, solved by semismooth Newton
_WINDOW = 2  # half-width of the kernel window updated during a sweep
_OMEGA_LOW = 0.3  # under-relaxation where the wedge-elastic term dominates
_BAND_OMEGA = 0.5  # under-relaxation of the cavitation-boundary band sweeps
_BAND_SWEEPS = 4
_BAND_WIDTH = 2  # nodes either side of the cavitation boundary
_PRE, _POST = 2, 2  # smoothing sweeps before and after the coarse-grid correction
_PRE_COARSE, _POST_COARSE = 2, 2  # ... on the coarser grids
_COARSE_NEWTON = 1  # Newton iterations on the coarsest grid per cycle (more: the same factors, slower)
_COARSE_REDUCTION = 1e-3  # ... stopped once its merit fell by this factor
_FLOOR_PROJECTION_COARSE = False  # the exact floor solve on the coarser grids too
_FLOOR_PROJECTION_MAX = 1500  # larger floor sets: a dense solve costs more than a cycle; skipped
_STALL = 0.8  # a cycle that reduces the merit by less than this factor twice in a row: stalled


def restrict_full_weighting(fine: FloatArray) -> FloatArray:
    """Return the 9-point full-weighting restriction of a node field (boundary rows 0)."""
    n = fine.shape[0]
    nc = (n - 1) // 2 + 1
    out = np.zeros((nc, nc))
    a = fine
    out[1:-1, 1:-1] = (
        4.0 * a[2:-2:2, 2:-2:2]
        + 2.0 * (a[1:-3:2, 2:-2:2] + a[3:-1:2, 2:-2:2] + a[2:-2:2, 1:-3:2] + a[2:-2:2, 3:-1:2])
        + a[1:-3:2, 1:-3:2]
        + a[3:-1:2, 3:-1:2]
        + a[1:-3:2, 3:-1:2]
        + a[3:-1:2, 1:-3:2]
    ) / 16.0
    return out


def prolong_bilinear(coarse: FloatArray) -> FloatArray:
    """Return the bilinear interpolation of a coarse node field onto the grid with twice the intervals."""
    nc = coarse.shape[0]
    n = 2 * (nc - 1) + 1
    c = coarse
    out = np.empty((n, n))
    out[::2, ::2] = c
    out[1::2, ::2] = 0.5 * (c[:-1] + c[1:])
    out[::2, 1::2] = 0.5 * (c[:, :-1] + c[:, 1:])
    out[1::2, 1::2] = 0.25 * (c[:-1, :-1] + c[1:, :-1] + c[:-1, 1:] + c[1:, 1:])
    return out


@dataclass(frozen=True)
class MultigridOutcome:
    """Result of :meth:`FASMultigrid.solve` (dimensionless state, model.md section 5).

    Attributes
    ----------
    pressure : ndarray (n, n)
        P of the best cycle (the lowest merit).
    ecc : ndarray (3,)
        X of that cycle.
    converged : bool
        Merit at most ``tol`` times the cold-start merit and load error at most ``load_tol``.
    merits : tuple of float
        Merit after each cycle over the cold-start merit (the first entry: the start).
    cycles : int
        V-cycles run.
    work_units : float
        Fine-grid operator applications (each one FFT deformation), coarse grids scaled by their
        node count.
    reason : str
        ``"converged"``, ``"stalled"``, ``"diverged"`` or ``"max_cycles"``.
    """

    pressure: FloatArray
    ecc: FloatArray
    converged: bool
    merits: tuple[float, ...]
    cycles: int
    work_units: float
    reason: str

    @property
    def convergence_factors(self) -> tuple[float, ...]:
        """Merit ratio of each cycle to the one before."""
        m = self.merits
        return tuple(m[k + 1] / m[k] for k in range(len(m) - 1) if m[k] > 0)


class _Level:
    """One grid of the hierarchy: its problem, FAS right-hand side and kernel window.

    ``defect_correction`` (the finest grid of a second-order wedge problem): the smoother and the
    defect use the first-order operator, and :meth:`smooth` sets the right-hand side to
    r_1(P) - r_2(P) before every smoothing step (see the module docstring).
    """

    operator: ReynoldsOperator  # the smoother's and the defect's operator (:meth:`sync_operator`)

    def __init__(self, prob: SteadyProblem, defect_correction: bool = False) -> None:
        self.prob = prob
        self.defect_correction = defect_correction
        self.sync_operator()
        n = prob.grid.n
        self.n = n
        c = n - 1
        self.kernel_window = np.ascontiguousarray(
            prob.influence[c - _WINDOW : c + _WINDOW + 1, c - _WINDOW : c + _WINDOW + 1]
        )
        self.rhs = np.zeros((n, n))
        # the sweeps' column blocks [1, a) and [b, n-1), relaxed at once, then the strip [a, b):
        # 2 max(w, 2) columns apart, so neither block reads or writes what the other writes
        reach = max(_WINDOW, 2)
        self._split = (n // 2 - reach, n // 2 + reach + 1)
        self.work = 0.0
        self.project_floor = True

    def coefficients(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float, float, float, int]:
        return self.operator._coefficients()

    def sync_operator(self) -> None:
        """Take the problem's operator (first-order copy of it under defect correction)."""
        op = self.prob.operator
        if self.defect_correction:
            self.operator = ReynoldsOperator(
                op.grid, op.omega, op.time_step, second_order=False, wedge_factor=op.wedge_factor
            )
        else:
            self.operator = op

    def set_defect_correction(self, pressure: FloatArray, film: FloatArray) -> None:
        """Set the right-hand side r_1(P) - r_2(P) (first- minus second-order residual at P)."""
        old = self.prob.film_old
        self.rhs = self.operator.residual(pressure, film, old) - self.prob.operator.residual(
            pressure, film, old
        )

    def film(self, pressure: FloatArray, ecc: FloatArray) -> FloatArray:
        self.work += 1.0
        return self.prob.film(pressure, ecc)

    def old_film(self, film: FloatArray) -> FloatArray:
        return film if self.prob.film_old is None else self.prob.film_old

    def residual(self, pressure: FloatArray, film: FloatArray) -> FloatArray:
        return self.operator.residual(pressure, film, self.prob.film_old)

    def smooth(
        self,
        pressure: FloatArray,
        ecc: FloatArray,
        sweeps: int,
        first_forward: bool,
        film: FloatArray | None = None,
    ) -> None:
        """Run ``sweeps`` Gauss-Seidel sweeps (theta order alternating), then the boundary band.

        ``film``: H(P, X) when the caller has it (saves the first FFT).  The band sweeps start
        from a fresh FFT film (with the film as the last sweep left it, the far field of its changes
        missing, a 257-node solve took 16 cycles instead of 12).
        """
        prob = self.prob
        # the kernels' arguments after (P, H, H_old, f): operator, kernel window, floor
        model = (*self.coefficients(), self.kernel_window, _WINDOW, prob.h0, prob.floor)
        a, b = self._split
        for k in range(sweeps):
            if k > 0 or film is None:
                film = self.film(pressure, ecc)
            if k == 0 and self.defect_correction:
                self.set_defect_correction(pressure, film)
            forward = (k % 2 == 0) == first_forward
            args = (pressure, film, self.old_film(film), self.rhs, *model, _OMEGA_LOW, forward)
            run_pair(kern.relax_sweep, (*args, 1, a), (*args, b, self.n - 1))
            kern.relax_sweep(*args, a, b)
        nodes = self._boundary_band(pressure)
        if nodes.size:
            film = self.film(pressure, ecc)
            band = (pressure, film, self.old_film(film), self.rhs, *model, _BAND_OMEGA)
            column = nodes % self.n
            left, right = nodes[column < a], nodes[column >= b]
            run_pair(kern.relax_nodes, (*band, left, _BAND_SWEEPS), (*band, right, _BAND_SWEEPS))
            kern.relax_nodes(*band, nodes[(column >= a) & (column < b)], _BAND_SWEEPS)
        if prob.floor and self.project_floor:
            self.floor_projection(pressure, ecc)

    def floor_projection(self, pressure: FloatArray, ecc: FloatArray) -> None:
        """Put the film of the boundary-film nodes exactly on the floor: K_FF dP_F = h0 - H_F.

        A sweep sets each floor node's film to h0 with the kernel window, and the far field of
        the later changes moves it again (by 0.1 % of h0 at 513 nodes, where D00 is small, so
        the floor rows' residual (H - h0)/D00 stalled the cycles near 2e-3).  The exact solve on
        the floor nodes (the merit's kinds; dense, a few hundred nodes) removes the drift.
        """
        prob = self.prob
        film = self.film(pressure, ecc)
        kind, _ = self.kinds_and_dual(pressure, film)
        nodes = np.flatnonzero(kind.ravel() == FLOOR).astype(np.int64)
        if nodes.size == 0 or nodes.size > _FLOOR_PROJECTION_MAX:
            log.debug("floor projection skipped: %d floor nodes", nodes.size)
            return
        block = np.empty((nodes.size, nodes.size))
        gather_influence(prob.influence, self.n, nodes, nodes, block)
        change = np.linalg.solve(block, prob.h0 - film.ravel()[nodes])
        flat = pressure.reshape(-1)
        flat[nodes] = np.maximum(flat[nodes] + change, 0.0)

    def _boundary_band(self, pressure: FloatArray) -> np.ndarray:
        wet = pressure > 0.0
        edge = wet & binary_dilation(~wet)
        band = binary_dilation(edge, iterations=_BAND_WIDTH)
        band[[0, -1], :] = False
        band[:, [0, -1]] = False
        return np.flatnonzero(band.ravel()).astype(np.int64)

    def kinds_and_dual(self, pressure: FloatArray, film: FloatArray) -> tuple[np.ndarray, FloatArray]:
        """Return the merit's node kinds (FLUID 0, CAVITATED 1, FLOOR 2; -1 on the edges) and f - r.

        The kinds are :func:`hipwear.steady_problem.node_kinds` of the residual r - f, the rule of the Newton
        merit (see the module docstring for why the FAS defect must use that rule).
        """
        prob = self.prob
        dual = self.rhs - self.residual(pressure, film)
        sigma = row_scaling(prob, pressure, film)
        kind = np.full(pressure.shape, -1)
        kind.ravel()[prob.interior] = node_kinds(prob, pressure, film, -dual, sigma)[0]
        return kind, dual


class FASMultigrid:
    """FAS V-cycles for one steady (or one time step's) problem; see the module docstring.

    Parameters
    ----------
    problem : hipwear.ehl.SteadyProblem
        The finest grid's problem (its grid must be 2**k + 1 with more than ``COARSEST`` nodes).
        Its load, angular velocity, time step, previous film and extra film are read at every
        cycle, so one hierarchy serves successive solves of the same problem object.
    """

    def __init__(self, problem: SteadyProblem) -> None:
        if not isinstance(problem, SteadyProblem):
            raise InvalidParameterError("problem must be a hipwear.ehl.SteadyProblem")
        n = problem.grid.n
        if n <= COARSEST or (n - 1) & (n - 2) or (n - 1) % (COARSEST - 1):
            raise InvalidParameterError(
                f"the multigrid needs a grid of 2**k + 1 nodes above {COARSEST}, got {n}"
            )
        self.problem = problem
        self._merit_solver: NewtonSolver | None = None
        self.levels = [_Level(problem, defect_correction=problem.operator.upwind_order != 0)]
        while n > COARSEST:
            n = (n - 1) // 2 + 1
            coarse = SteadyProblem(
                problem.params,
                problem.load,
                problem.omega,
                grid_nodes=n,
                time_step=problem.operator.time_step,
                wedge_scheme="first_order",
            )
            self.levels.append(_Level(coarse))
            self.levels[-1].project_floor = _FLOOR_PROJECTION_COARSE

    # -- one V-cycle --------------------------------------------------------------------
    def _sync(self) -> None:
        """Copy the operating point and the previous film of the finest problem to the coarse ones."""
        fine = self.problem
        for lev in self.levels[1:]:
            p = lev.prob
            p.set_operating_point(fine.load, fine.omega, fine.operator.time_step)
            p.operator.wedge_factor = fine.operator.wedge_factor
        for lev in self.levels:
            lev.sync_operator()

    def cycle(
        self, pressure: FloatArray, ecc: FloatArray, level: int = 0, film: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Run one V-cycle from ``level`` on (P, X); return the new (P, X) (P modified in place).

        ``film``: H(P, X) of the start state when known (the coarse levels' start film is the
        injected fine film by construction).
        """
        lev = self.levels[level]
        if level == len(self.levels) - 1:
            return self._coarsest(lev, pressure, ecc)
        lev.smooth(pressure, ecc, _PRE if level == 0 else _PRE_COARSE, True, film)
        film = lev.film(pressure, ecc)
        kind, dual = lev.kinds_and_dual(pressure, film)
        defect = np.where(kind == FLUID, dual, 0.0)
        lc = self.levels[level + 1]
        cp = lc.prob
        p_c0 = np.ascontiguousarray(pressure[::2, ::2])
        if lev.prob.film_old is not None:
            cp.film_old = np.ascontiguousarray(lev.prob.film_old[::2, ::2])
        film_c0 = np.ascontiguousarray(film[::2, ::2])
        # the FAS film offset: the coarse film at I P is the injected fine film
        lc.work += 1.0
        cp.extra_film = film_c0 - cp.rigid_film(ecc) - cp.deformation(p_c0)
        lc.rhs = lc.residual(p_c0, film_c0) + restrict_full_weighting(defect)
        cp.w_target = cp.load_of(p_c0) + (lev.prob.w_target - lev.prob.load_of(pressure))
        p_c, ecc = self.cycle(p_c0.copy(), ecc.copy(), level + 1, film_c0.copy())
        pressure += prolong_bilinear(p_c - p_c0)
        np.maximum(pressure, 0.0, out=pressure)
        pressure[[0, -1], :] = 0.0
        pressure[:, [0, -1]] = 0.0
        lev.smooth(pressure, ecc, _POST if level == 0 else _POST_COARSE, False)
        return pressure, ecc

    def _coarsest(self, lev: _Level, pressure: FloatArray, ecc: FloatArray) -> tuple[FloatArray, FloatArray]:
        prob = lev.prob
        prob.reynolds_rhs = lev.rhs
        try:
            solver = NewtonSolver(prob)
            film = prob.film(pressure, ecc)
            start = solver.evaluate(pressure, ecc, row_scaling(prob, pressure, film), film=film)
            tol = _COARSE_REDUCTION * start.merit / solver.reference_merit()
            it, _, _, _ = damped_newton(
                prob, pressure, ecc, tol=tol, load_tol=math.inf, max_iter=_COARSE_NEWTON, solver=solver
            )
        finally:
            prob.reynolds_rhs = None
        lev.work += solver.work
        return np.array(it.pressure), np.array(it.ecc)

    # -- the solve ----------------------------------------------------------------------
    def merit(self, pressure: FloatArray, ecc: FloatArray) -> tuple[float, float, FloatArray]:
        """Return (merit over the cold-start merit, load error, film H(P, X)) of the finest problem."""
        prob = self.problem
        solver = self._merit_solver
        if solver is None:
            solver = self._merit_solver = NewtonSolver(prob)
        film = self.levels[0].film(pressure, ecc)
        it = solver.evaluate(pressure, ecc, row_scaling(prob, pressure, film), film=film)
        return it.merit / solver.reference_merit(), float(np.linalg.norm(it.load_err)), film

    def work_units(self) -> float:
        """Fine-grid work units spent so far (coarse levels scaled by their node count)."""
        n0 = self.levels[0].n - 1
        return sum(lev.work * ((lev.n - 1) / n0) ** 2 for lev in self.levels)

    def solve(
        self, pressure: FloatArray, ecc: FloatArray, *, tol: float, load_tol: float, max_cycles: int = 30
    ) -> MultigridOutcome:
        """Run V-cycles from (P, X) until the merit is at most ``tol`` (or it stalls or diverges).

        Returns the best state seen (never a worse one than the start), so a caller may finish
        with Newton from it when the cycles stall.
        """
        self._sync()
        p = np.array(pressure, dtype=float)
        x = np.array(ecc, dtype=float)
        self._merit_solver = None  # its reference merit belongs to the operating point
        m0, load0, film = self.merit(p, x)
        merits = [m0]
        best = (m0, p.copy(), x.copy())
        if m0 <= tol and load0 <= load_tol:
            return MultigridOutcome(p, x, True, tuple(merits), 0, self.work_units(), "converged")
        slow = 0
        reason = "max_cycles"
        converged = False
        for _ in range(max_cycles):
            p, x = self.cycle(p, x, 0, film)
            m, load, film = self.merit(p, x)
            prev = merits[-1]
            merits.append(m)
            log.debug("FAS cycle %d merit %.3e load %.2e", len(merits) - 1, m, load)
            if not math.isfinite(m) or m > 10.0 * m0:
                reason = "diverged"
                break
            if m < best[0]:
                best = (m, p.copy(), x.copy())
            if m <= tol and load <= load_tol:
                reason, converged = "converged", True
                break
            slow = slow + 1 if m > _STALL * prev else 0
            if slow >= 2:
                reason = "stalled"
                break
        _, p_best, x_best = best
        return MultigridOutcome(
            p_best, x_best, converged, tuple(merits), len(merits) - 1, self.work_units(), reason
        )
