"""Steady elastohydrodynamic solve of the ball-in-socket joint (model.md sections 2-5, 11).

Unknowns: the dimensionless pressure P at the interior nodes and the eccentricity X = e/c.
Equations, node by node, as one semismooth complementarity system (model.md 3.2 and 2)::

    min( P,  (H - H0) / D00,  -sigma r ) = 0          (the floor term only when the floor is on)

where r is the Reynolds residual (model.md 3.3), H = 1 - X.r_hat + Dl the film (section 2) and
Dl the ESDC deformation (section 6).  A node is *cavitated* (P = 0, r <= 0), *fluid* (r = 0) or
a *boundary-film* node (H = H0, r <= 0: the floor pressure exceeds what Reynolds alone would
give).  The load balance (model.md section 4, Eq. L1) closes the system for X, in all three
directions (X is never assumed parallel to the load).

Solution method: damped semismooth Newton on the whole system.  The Newton equations are solved
by right-preconditioned GMRES (:mod:`hipwear.krylov`) on the exact Jacobian (the elastic part
applied by FFT), preconditioned by the exact Jacobian restricted to a contact window (dense
elastic block) and to its local part elsewhere, factorised by a Schur complement (the far
field, dr/dP of the Poiseuille terms alone, by a sparse Cholesky: :mod:`hipwear.cholesky`);
where the window exceeds ``_DENSE_WINDOW_MAX`` nodes (257 and 513 nodes at 3 kN) by the
semi-system instead: the local Jacobian with the elastic self-term D00 in every dr/dH entry,
one sparse LU, no dense block.  This replaces the point relaxation that stalls in the stiff hip
regime (moving-load parameter M ~ 700-900, model.md 11 item 1).

Units: SI at the interface (``SteadyResult``); dimensionless inside (model.md section 5).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeAlias

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from ._kernels import reynolds as reynolds_kernels
from ._kernels.assembly import local_jacobian_csr as assemble_local_jacobian
from ._kernels.elastic import gather_influence
from ._parallel import start
from .cholesky import ScaledSymmetricSolver, grid_elimination_rank
from .errors import ConvergenceError, FilmCollapseError, InvalidParameterError
from .grid import CupGrid, FloatArray
from .krylov import gmres
from .params import HipParams, Numerics, OperatingPoint
from .reference import hamrock_dowson, hertz_ball_in_socket
from .reynolds import ReynoldsOperator
from .row_update import RowUpdatedSolver, row_updated

__all__ = [
    "SolveMemory",
    "SteadyProblem",
    "SteadyResult",
    "admissible_pressure",
    "interpolate_field",
    "solve_steady",
]

log = logging.getLogger(__name__)

# what a Newton direction is preconditioned with: a factorisation, or one with rows replaced
_Preconditioner: TypeAlias = "_SchurPreconditioner | RowUpdatedSolver"

FLUID, CAVITATED, FLOOR = 0, 1, 2

SEQUENCE_ABOVE = 65  # cold starts on finer grids begin on the next coarser grid
# the multigrid's cold start solves the next coarser grid to this residual only (measured at 257
# nodes: a 129-node start at 1e-3 or at 1e-8 leaves the same 12 fine V-cycles; 0.73 s against 2.04 s)
_FMG_START_TOLERANCE = 1e-3
# Numerics.solver = "auto" uses the multigrid from this grid on (measured, Head 28 cold starts in one
# process: 129 nodes 1.5 s multigrid against 1.2 s Newton; 257 nodes 3.1 against 4.9-5.1 s; 513
# nodes 14.8 against 40.7 s, the machine loaded)
AUTO_MULTIGRID_FROM = 257
_MULTIGRID_FLOOR_FRACTION = 0.5  # above this share of the load on the floor (coarse start): Newton
_START_SPEED_FACTOR = 10.0  # cold start at 10x eta*omega (film ~4.5x thicker)
_SPEED_STEP = 3.0  # continuation step in eta*omega, refined on failure
_MIN_SPEED_STEP = 1.02  # below this step a failure means the branch ends (fold)
_MAX_FILM_CHANGE = 0.5  # largest relative film change of one Newton step
_DENSE_BLOCK = 1024  # columns per block when the dense elastic block is assembled
_DENSE_WINDOW_MAX = 3000  # larger windows use the semi-system preconditioner (no dense block)
_GMRES_RTOL = 1e-3  # relative tolerance of a Newton direction's GMRES (see _forcing) ...
_GMRES_RTOL_MAX = 0.1  # ... and its loosest value near the solution
_GMRES_REBUILD = 30  # rebuild the preconditioner when GMRES needed more iterations than this
_KIND_CHANGES = 200  # ... or when more than window/_KIND_CHANGES nodes changed kind
_SINGLE_SCHUR_ABOVE = 200  # larger Schur complements are factorised in single precision
_STORED_REBUILD = 5  # a stored preconditioner (previous cycle) is dropped after more GMRES iterations
_ROW_UPDATE_MAX = 8  # up to this many kind changes update the kept preconditioner's rows (else rebuild)
MEMORY_BUDGET_MB = 1536.0  # default bound on what a SolveMemory keeps (grids up to MEMORY_GRID_LIMIT)
MEMORY_GRID_LIMIT = 129  # above this grid the transient driver keeps nothing unless asked
# the dense window covers nodes with p above this share of p_max ... (session 12: 3e-2 instead
# of 1e-2; a 129-node wear update 29.9 against 37.5 s, as many GMRES iterations: the window's
# dense LU grows with its size cubed; at 65 nodes the same time, 1 MC in 43.7 s with either)
_WINDOW_PRESSURE = 3e-2
_WINDOW_MARGIN_DIV = 32  # ... dilated by n // this many nodes (at least 2)


@dataclass(frozen=True)
class SteadyResult:
    """Converged steady EHL solution in SI units.

    Attributes
    ----------
    pressure, film, deformation : ndarray, shape (n, n)
        p (Pa), h (m) and delta (m) on the cup grid.
    h_min_m, h_central_m : float
        Minimum film over the domain and film at the node nearest the load direction (m),
        model.md 10.1.
    p_max_pa : float
        Peak pressure (Pa).
    eccentricity_m : ndarray, shape (3,)
        Head-centre position e relative to the cup centre (m).
    load_error : float
        |F - F_p| / |F|.
    floor_fraction : float
        Fraction of the load carried by boundary-film (floor) nodes.
    residual_reduction : float
        Final scaled residual over that of the cold (Hertzian) start at full speed.
    history : tuple of float
        Scaled residual (merit) after each Newton iteration of the final solve, over its start.
    iterations, work_units : int
        Newton iterations; work units = fine-grid operator applications (residuals plus
        Jacobian-vector products, each one FFT deformation).
    multigrid_cycles : int
        FAS V-cycles on the final grid (``Numerics.solver = "multigrid"``; 0 with Newton).
    seconds : float
        Solve time (kernel construction and compilation excluded).
    """

    grid: CupGrid = field(repr=False)
    pressure: FloatArray = field(repr=False)
    film: FloatArray = field(repr=False)
    deformation: FloatArray = field(repr=False)
    h_min_m: float
    h_central_m: float
    p_max_pa: float
    eccentricity_m: FloatArray
    load_error: float
    floor_fraction: float
    residual_reduction: float
    iterations: int
    work_units: int
    seconds: float
    converged: bool
    kernel: str
    n_floor_nodes: int
    history: tuple[float, ...] = ()
    multigrid_cycles: int = 0

    def to_json_dict(self) -> dict[str, Any]:
        """Return the CLI's JSON record (keys are part of the contract, issue 2)."""
        return {
            "h_min_nm": self.h_min_m * 1e9,
            "h_central_nm": self.h_central_m * 1e9,
            "p_max_MPa": self.p_max_pa * 1e-6,
            "eccentricity_um": [float(x) * 1e6 for x in self.eccentricity_m],
            "load_error": self.load_error,
            "grid": self.grid.n,
            "work_units": self.work_units,
            "seconds": self.seconds,
            "iterations": self.iterations,
            "multigrid_cycles": self.multigrid_cycles,
            "converged": self.converged,
            "floor_fraction": self.floor_fraction,
            "n_floor_nodes": self.n_floor_nodes,
            "residual_reduction": self.residual_reduction,
            "kernel": self.kernel,
        }


class SolveMemory:
    """What a sequence of related solves may reuse: the same time step of successive gait cycles.

    Each entry, under a key (the step index), holds the factorised preconditioner of the last
    Newton iteration of that solve (or its row update, :meth:`_NewtonSolver._row_updated`) and
    its reference merit (the convergence scale,
    :meth:`_NewtonSolver.reference_merit`).  In a periodic cycle the Jacobian of step k barely
    changes from one cycle to the next, so the stored factorisation preconditions the next cycle's
    step k as well as a fresh one (measured, 129 nodes: 0.21 GMRES iterations per Newton iteration
    either way) and its build (about 60 % of a warm step) is saved.  A stale preconditioner only
    costs GMRES iterations, never accuracy (GMRES runs on the exact Jacobian); one that needed more
    than ``_STORED_REBUILD`` of them is dropped, and the next build (the next Newton iteration, or
    the same step of the next cycle) is stored instead.

    The owner clears the memory whenever the geometry changes (the transient driver does at the
    start of every :meth:`~hipwear.transient.CycleSolver.run`, i.e. after every wear update), so a
    resumed run repeats an uninterrupted one exactly.

    Parameters
    ----------
    budget_mb : float
        Largest total size of the stored factorisations (MB); entries that would exceed it are not
        stored (those steps then build their preconditioner every cycle).  Measured per gait
        cycle of 100 steps (Head 28): 0.12 GB at 65 nodes, 0.97 GB at 129 (about 8 times more per
        grid doubling: the dense Schur complement grows with the square of the contact's nodes).
    """

    def __init__(self, budget_mb: float = MEMORY_BUDGET_MB) -> None:
        if not (math.isfinite(budget_mb) and budget_mb >= 0):
            raise InvalidParameterError(f"budget_mb = {budget_mb!r} must be a non-negative number of MB")
        self.budget_bytes = int(budget_mb * 1e6)
        self._preconditioners: dict[Any, _Preconditioner] = {}
        self._references: dict[Any, float] = {}
        self.nbytes = 0

    def __len__(self) -> int:
        return len(self._preconditioners)

    def clear(self) -> None:
        """Forget everything (the geometry changed)."""
        self._preconditioners.clear()
        self._references.clear()
        self.nbytes = 0

    def preconditioner(self, key: Any) -> _Preconditioner | None:
        """Return the stored preconditioner of ``key`` (None if there is none)."""
        return self._preconditioners.get(key)

    def store_preconditioner(self, key: Any, precond: _Preconditioner) -> None:
        """Keep ``precond`` under ``key`` (replacing the old one) if the budget allows."""
        self.discard(key)
        if self.nbytes + precond.nbytes <= self.budget_bytes:
            self._preconditioners[key] = precond
            self.nbytes += precond.nbytes

    def discard(self, key: Any) -> None:
        """Forget the preconditioner of ``key`` (it no longer preconditions well)."""
        old = self._preconditioners.pop(key, None)
        if old is not None:
            self.nbytes -= old.nbytes

    def reference(self, key: Any) -> float | None:
        """Return the stored reference merit of ``key`` (None if there is none)."""
        return self._references.get(key)

    def store_reference(self, key: Any, value: float) -> None:
        """Keep the reference merit of ``key``."""
        self._references[key] = value


class SteadyProblem:
    """Assembled steady problem: grid, kernel, scales, operator.  Build once, solve many.

    Parameters
    ----------
    params : HipParams
        Geometry, materials, lubricant, numerics.
    load : array_like, shape (3,)
        Force on the head F (N), cup frame (model.md section 0).
    omega : array_like, shape (3,)
        Head angular velocity (rad/s), cup frame.
    kernel : object, optional
        Prebuilt elastic kernel with ``influence`` (2n-1, 2n-1) in m/Pa and ``deformation(p)``;
        built from ``params`` when omitted.
    grid_nodes : int, optional
        Override of ``params.numerics.grid`` by any odd size (verification at 97 nodes, model.md 10.7).
    time_step : float, optional
        Time step Dt (s) of a transient step (backward-Euler squeeze term, model.md 3.3); then
        ``film_old`` (dimensionless H of the previous step, same grid) must be set before solving.
        None: steady.
    wedge_scheme : str, optional
        Override of ``params.numerics.wedge_scheme`` (the multigrid's coarse grids: first order).

    Notes
    -----
    :meth:`set_operating_point` moves a built problem to the next time step without rebuilding
    the kernel (the transient driver's use).  With ``memory`` (a :class:`SolveMemory`) and
    ``memory_key`` set, a solve reuses and stores its preconditioner and reference merit under
    that key (the driver sets the step index; None: no reuse).
    """

    def __init__(
        self,
        params: HipParams,
        load: FloatArray,
        omega: FloatArray,
        kernel: Any = None,
        grid_nodes: int | None = None,
        time_step: float | None = None,
        wedge_scheme: str | None = None,
    ) -> None:
        geo, num = params.geometry, params.numerics
        self.params = params
        if wedge_scheme is not None and wedge_scheme not in Numerics.param.wedge_scheme.objects:
            raise InvalidParameterError(
                f"wedge_scheme must be one of {', '.join(Numerics.param.wedge_scheme.objects)}, "
                f"got {wedge_scheme!r}"
            )
        self.wedge_scheme = num.wedge_scheme if wedge_scheme is None else wedge_scheme
        self.radius = geo.head_radius_m
        self.clearance = geo.radial_clearance_m
        self.viscosity = params.lubricant.viscosity
        self.grid = CupGrid(num.grid if grid_nodes is None else grid_nodes, geo.inclination_rad, self.radius)
        if kernel is None:
            from .elasticity import ElasticKernel

            kernel = ElasticKernel.build(self.grid, geo, params.material, num.kernel)
        self.kernel = kernel
        self.kernel_name = num.kernel
        # scales of model.md section 5 (omega_0 = 1 rad/s)
        self.p_scale = self.viscosity * self.radius**2 / self.clearance**2
        self.w_scale = self.p_scale * self.radius**2
        self.d_scale = self.p_scale / self.clearance
        self.influence = np.asarray(kernel.influence) * self.d_scale
        n = self.grid.n
        self.d00 = float(self.influence[n - 1, n - 1])
        self.floor = num.floor
        self.h0 = num.floor_thickness_m / self.clearance
        self.film_old: FloatArray | None = None
        self.set_operating_point(load, omega, time_step)
        self.interior = np.array(
            [i * n + j for i in range(1, n - 1) for j in range(1, n - 1)], dtype=np.int64
        )
        self.rigid_shape = np.ascontiguousarray(self.grid.r_hat.reshape(3, -1).T)  # (n*n, 3)
        self.load_rows = self.grid.weights.ravel()[None, :] * self.grid.r_hat.reshape(3, -1)  # (3, n*n)
        self.extra_film: FloatArray = np.zeros(self.grid.shape)
        # FAS right-hand side of the Reynolds rows (the multigrid's coarse problems; None: 0)
        self.reynolds_rhs: FloatArray | None = None
        self.memory: SolveMemory | None = None
        self.memory_key: Any = None

    def set_operating_point(
        self, load: FloatArray, omega: FloatArray, time_step: float | None = None
    ) -> None:
        """Set the load F (N), angular velocity (rad/s) and time step (s, None: steady)."""
        load = np.asarray(load, dtype=float).reshape(3)
        omega = np.asarray(omega, dtype=float).reshape(3)
        if not np.all(np.isfinite(load)) or np.linalg.norm(load) <= 0:
            raise InvalidParameterError("load must be a finite, non-zero force vector in N")
        if not np.all(np.isfinite(omega)):
            raise InvalidParameterError("omega must be a finite angular velocity vector in rad/s")
        if time_step is not None and not (np.isfinite(time_step) and time_step > 0):
            raise InvalidParameterError(f"time_step must be a positive number of seconds, got {time_step!r}")
        self.load = load
        self.omega = omega
        self.w_target = load / self.w_scale
        # dimensionless time T = omega_0 t with omega_0 = 1 rad/s (model.md section 5)
        self.operator = ReynoldsOperator(
            self.grid,
            omega,
            time_step,
            second_order=self.wedge_scheme != "first_order",
            limiter=self.wedge_scheme == "second_order_limited",
        )

    # -- model evaluation -------------------------------------------------------------
    def deformation(self, pressure: FloatArray) -> FloatArray:
        """Return the dimensionless deformation Dl of a dimensionless pressure field."""
        return np.asarray(self.kernel.deformation(pressure)) * self.d_scale

    def rigid_film(self, ecc: FloatArray) -> FloatArray:
        """Return the rigid gap 1 - X.r_hat of the eccentric spheres (dimensionless), model.md section 2."""
        return 1.0 - np.tensordot(ecc, self.grid.r_hat, axes=1)

    def film(self, pressure: FloatArray, ecc: FloatArray) -> FloatArray:
        """Return H = 1 - X.r_hat + Dl (+ wear/extra film), model.md section 2."""
        return self.rigid_film(ecc) + self.deformation(pressure) + self.extra_film

    def load_of(self, pressure: FloatArray) -> FloatArray:
        """Return the dimensionless fluid force W_p = sum P w r_hat (model.md Eq. L1)."""
        return self.load_rows @ pressure.ravel()


@dataclass
class _Iterate:
    pressure: FloatArray
    ecc: FloatArray
    film: FloatArray
    residual: FloatArray
    phi: FloatArray
    kind: np.ndarray
    load_err: FloatArray
    merit: float


@dataclass
class _Linearisation:
    """The Jacobian of one iterate (reduced numbering, see :meth:`_NewtonSolver.linearise`)."""

    local_jacobian: Callable[[], sp.csr_matrix]
    d_h: sp.csr_matrix
    fluid_pos: np.ndarray
    cav_pos: np.ndarray
    floor_pos: np.ndarray
    rows_red: np.ndarray
    cols_red: np.ndarray
    vals: FloatArray
    load_rows: FloatArray


@dataclass
class _KeptPreconditioner:
    """The preconditioner a Newton solve keeps, with what it was built at.

    ``window`` and ``kind`` are None for one stored by the same step of the previous cycle, and
    ``lin`` (the linearisation it was built from) is None for that one and for the semi-system.  ``columns``
    holds the solves M^-1 e_i of its row updates (:meth:`_NewtonSolver._row_updated`) and
    ``border_mask`` the column mask of their rows outside the window.
    """

    precond: _Preconditioner
    window: np.ndarray | None = None
    kind: np.ndarray | None = None
    lin: _Linearisation | None = None
    columns: dict[int, FloatArray] = field(default_factory=dict)
    border_mask: sp.csr_matrix | None = None


class _NewtonSolver:
    """Damped semismooth Newton with a Schur-preconditioned GMRES inner solve."""

    def __init__(self, prob: SteadyProblem) -> None:
        self.prob = prob
        self.work = 0
        n = prob.grid.n
        self.n = n
        self.interior = prob.interior
        self.idx_of = -np.ones(n * n, dtype=np.int64)
        self.idx_of[self.interior] = np.arange(self.interior.size)
        self._cache: _KeptPreconditioner | None = None
        memory, key = prob.memory, prob.memory_key
        self._memory = memory if memory is not None and key is not None else None
        self._key = key
        stored = None if self._memory is None else self._memory.preconditioner(key)
        if stored is not None:
            # window and kinds unknown (None): kept while GMRES stays fast (see _preconditioner)
            self._cache = _KeptPreconditioner(stored)
        self.gmres_iterations = 0
        self.rebuilds = 0
        self._far: tuple[FloatArray, np.ndarray] | None = None
        self.history: list[float] = []
        self._reference: float | None = None

    # -- evaluation ---------------------------------------------------------------
    def evaluate(
        self, pressure: FloatArray, ecc: FloatArray, sigma: FloatArray, film: FloatArray | None = None
    ) -> _Iterate:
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

    def rescore(self, it: _Iterate, sigma: FloatArray) -> _Iterate:
        """Return ``it`` with its active sets and merit for a new row scaling (film and residual reused)."""
        return self._score(it.pressure, it.ecc, it.film, it.residual, sigma)

    def _score(
        self, pressure: FloatArray, ecc: FloatArray, film: FloatArray, res: FloatArray, sigma: FloatArray
    ) -> _Iterate:
        prob = self.prob
        kind_mapped, phi = node_kinds(prob, pressure, film, res, sigma)
        load_err = (prob.load_of(pressure) - prob.w_target) / np.linalg.norm(prob.w_target)
        pscale = self.pressure_scale
        merit = math.sqrt(float(np.sum((phi / pscale) ** 2)) + float(np.sum(load_err**2)))
        return _Iterate(pressure, ecc, film, res, phi, kind_mapped, load_err, merit)

    # -- linear algebra ----------------------------------------------------------
    def _dense_elastic(self, rows_flat: np.ndarray, cols_flat: np.ndarray) -> FloatArray:
        """Return Dbar[rows, cols] (dimensionless deformation at rows per unit P at cols)."""
        out = np.empty((rows_flat.size, cols_flat.size))
        gather_influence(
            self.prob.influence,
            self.n,
            np.ascontiguousarray(rows_flat, dtype=np.int64),
            np.ascontiguousarray(cols_flat, dtype=np.int64),
            out,
        )
        return out

    def linearise(self, it: _Iterate) -> _Linearisation:
        """Return the Jacobian of the semismooth system at ``it`` in reduced numbering.

        Columns: the interior nodes (0..m-1), then X (m..m+2); rows alike (node rows by kind:
        Reynolds, P or H - H0; then the three load rows).  The local part is kept as triplets
        (assembled only when a preconditioner is built); the elastic part is d_h times the FFT
        deformation.
        """
        prob = self.prob
        m = self.interior.size
        kind = it.kind
        fluid_rows = self.interior[kind == FLUID]
        d_p, d_h = prob.operator.jacobian(it.pressure, it.film, fluid_rows)
        # reduced column numbering: interior nodes (0..m-1) then X (m..m+2)
        to_red = self.idx_of
        d_p = d_p.tocoo()
        keep = to_red[d_p.col] >= 0
        fluid_pos = np.flatnonzero(kind == FLUID)
        rows_red = fluid_pos[d_p.row[keep]]
        cols_red = to_red[d_p.col[keep]]
        vals = d_p.data[keep]
        # dr/dX = dr/dH * (-r_hat)
        drdx = -(d_h @ prob.rigid_shape)  # (n_fluid, 3)
        cav_pos = np.flatnonzero(kind == CAVITATED)
        floor_pos = np.flatnonzero(kind == FLOOR)
        lr = prob.load_rows[:, self.interior] / np.linalg.norm(prob.w_target)

        assembled: list[sp.csr_matrix] = []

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
                np.ascontiguousarray(prob.rigid_shape[self.interior[floor_pos]]),
                np.ascontiguousarray(lr),
            )
            assembled.append(sp.csr_matrix((data, indices, indptr), shape=(m + 3, m + 3)))
            return assembled[0]

        return _Linearisation(
            local_jacobian, d_h, fluid_pos, cav_pos, floor_pos, rows_red, cols_red, vals, lr
        )

    def newton_direction(
        self, it: _Iterate, window: np.ndarray, rtol: float, sigma: FloatArray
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

        def matvec(v: FloatArray) -> FloatArray:
            self.work += 1
            return scale * self._apply_jacobian(lin, v)

        def apply_precond(b: FloatArray) -> FloatArray:
            return precond.solve(b / scale)

        def run_gmres(restart: int, maxiter: int) -> tuple[FloatArray, int]:
            out = gmres(matvec, apply_precond, rhs, rtol=rtol, restart=restart, maxiter=maxiter)
            count[0] += out.iterations
            if not np.all(np.isfinite(out.x)):
                raise ConvergenceError("GMRES failed: non-finite Newton direction")
            return out.x, 0 if out.converged else 1

        count = [0]
        if kept:
            # a kept (stale) preconditioner gets a short budget; past it, a fresh one is cheaper
            # than the long GMRES a stale one can need (measured at 257 nodes: 133-160 iterations)
            sol, info = run_gmres(_GMRES_REBUILD // 3, 3)  # restarts check the true residual
            if info > 0:
                self._cache = None
                if self._memory is not None:
                    self._memory.discard(self._key)
                precond = self._preconditioner(lin, it, window)
                sol, info = run_gmres(40, 4)
        else:
            sol, info = run_gmres(40, 4)
        self.gmres_iterations = count[0]
        if self._memory is not None and self._cache is not None and self._cache.window is None:
            if count[0] > _STORED_REBUILD:
                # stale (built at another iterate or before the state moved): the next Newton
                # iteration, or else the same step of the next cycle, builds and stores a fresh one
                self._memory.discard(self._key)
        dp = np.zeros(n2)
        dp[self.interior] = sol[:m]
        return dp.reshape(self.n, self.n), sol[m:]

    def _preconditioner(self, lin: _Linearisation, it: _Iterate, window: np.ndarray) -> _Preconditioner:
        """Return the Schur preconditioner, rebuilt only when the active set or window moved.

        ``lin.local_jacobian()`` assembles the local (sparse) part of the Jacobian, reduced
        numbering; called only for a rebuild or a row update.

        A stale preconditioner only costs GMRES iterations (the Jacobian itself is always exact),
        so it is kept while GMRES converged quickly last time and the window is unchanged; where
        nodes changed kind since its build (beyond ``window.size // _KIND_CHANGES``), their rows
        are replaced (:meth:`_row_updated`) or, for more than ``_ROW_UPDATE_MAX`` of them, it is
        rebuilt.
        One stored by the same step of the previous cycle (:class:`SolveMemory`; its window and
        kinds are not kept) is used while GMRES needs at most ``_STORED_REBUILD`` iterations
        (:meth:`newton_direction` drops it from the memory otherwise).
        """
        cached = self._cache
        if cached is not None:
            if cached.window is None or cached.kind is None:
                if self.gmres_iterations <= _STORED_REBUILD:
                    return cached.precond
            elif self.gmres_iterations <= _GMRES_REBUILD and np.array_equal(cached.window, window):
                flips = np.flatnonzero(cached.kind != it.kind)
                if flips.size <= max(1, window.size // _KIND_CHANGES):
                    return cached.precond
                updated = self._row_updated(cached, lin, flips, it.kind)
                if updated is not None:
                    if self._memory is not None:
                        # the last iteration's preconditioner is what the next cycle's step reuses
                        self._memory.store_preconditioner(self._key, updated)
                    return updated
        kept_lin = None  # the rows a row update replaces: the dense-window preconditioner's only
        if window.size > _DENSE_WINDOW_MAX:
            precond = self._semi_system_preconditioner(lin, it)
        else:
            precond = self._dense_window_preconditioner(lin, it, window)
            kept_lin = lin
        self._cache = _KeptPreconditioner(precond, window.copy(), it.kind.copy(), kept_lin)
        self.rebuilds += 1
        if self._memory is not None:
            self._memory.store_preconditioner(self._key, precond)
        return precond

    def _row_updated(
        self, cached: _KeptPreconditioner, lin: _Linearisation, flips: np.ndarray, kind_now: np.ndarray
    ) -> RowUpdatedSolver | None:
        """Return the kept preconditioner with the rows of the nodes ``flips`` made current, or None.

        The rows of the dense-window preconditioner M (:class:`_SchurPreconditioner`): a node
        outside the window has its local Jacobian row without the couplings to the window's
        non-cavitated nodes (the dropped border couplings); a window node has its whole local
        row plus its elastic row over the window columns (fluid: dr/dH times the deformation;
        floor: the deformation less the self-term the local row holds; cavitated: none).  The
        rows of the nodes that changed kind since the build are replaced by their rows at
        ``lin`` through the Woodbury identity (:mod:`hipwear.row_update`), at one solve with M
        per changed node.  None (rebuild) when more than ``_ROW_UPDATE_MAX`` nodes changed, or
        when the updated matrix is near singular.  With a window-proportional limit instead
        (window/25: 5-11 nodes at 65, 20-38 at 129) the solves of the larger updates cost about
        the builds they saved at 129 nodes, and the stored columns raised the peak memory there
        by 9 % (README, session 15).
        """
        precond, window, kind, built = cached.precond, cached.window, cached.kind, cached.lin
        if window is None or kind is None or built is None:
            return None
        if flips.size > _ROW_UPDATE_MAX:
            return None
        local = built.local_jacobian()
        win_red = self.idx_of[window]
        if cached.border_mask is None:
            keep = np.ones(local.shape[1])
            keep[win_red[kind[win_red] != CAVITATED]] = 0.0
            cached.border_mask = sp.diags(keep, format="csr")
        change = lin.local_jacobian()[flips] - local[flips]
        in_window = np.isin(flips, win_red)
        delta = np.where(in_window[:, None], change.toarray(), (change @ cached.border_mask).toarray())
        for row in np.flatnonzero(in_window).tolist():
            node = int(flips[row])
            delta[row, win_red] += self._window_elastic_row(lin, node, window, int(kind_now[node]))
            delta[row, win_red] -= self._window_elastic_row(built, node, window, int(kind[node]))
        return row_updated(precond, flips, sp.csr_matrix(delta), cached.columns)

    def _window_elastic_row(
        self, lin: _Linearisation, node: int, window: np.ndarray, kind: int
    ) -> FloatArray:
        """Return a window node's elastic row in the dense-window preconditioner.

        ``node`` is a reduced index, of kind ``kind`` at the linearisation ``lin``; the row runs
        over the window columns (:meth:`_dense_window_preconditioner`).
        """
        flat = int(self.interior[node])
        if kind == FLUID:
            a = int(np.searchsorted(lin.fluid_pos, node))
            row = lin.d_h[a]
            dep = np.asarray(row.indices, dtype=np.int64)
            return np.asarray(row.data @ self._dense_elastic(dep, window))
        if kind == FLOOR:
            out = self._dense_elastic(np.array([flat], dtype=np.int64), window)[0]
            out[np.searchsorted(window, flat)] -= self.prob.d00
            return out
        return np.zeros(window.size)

    def _semi_system_preconditioner(self, lin: _Linearisation, it: _Iterate) -> _SchurPreconditioner:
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
        return _SchurPreconditioner(
            (lin.local_jacobian() + self_term).tocsr(),
            np.zeros(0, dtype=np.int64),
            np.zeros(0, dtype=bool),
            np.zeros((0, 0)),
            np.flatnonzero(it.kind == CAVITATED),
            self.interior.size,
            exact_border=False,
        )

    def _dense_window_preconditioner(
        self, lin: _Linearisation, it: _Iterate, window: np.ndarray
    ) -> _SchurPreconditioner:
        """Return the exact solve of the local Jacobian plus the dense elastic block of the window."""
        prob = self.prob
        d_h, fluid_pos = lin.d_h, lin.fluid_pos
        win_red = self.idx_of[window]
        win_kind = it.kind[win_red]
        cav = win_kind == CAVITATED
        # rows of the non-cavitated window nodes (fluid: dr/dH times the deformation; floor: H)
        active_kind = win_kind[~cav]
        # columns: the non-cavitated window nodes, then the cavitated ones (``dense_split``);
        # every row is written below (fluid or floor)
        columns = np.concatenate([window[~cav], window[cav]])
        wf = active_kind == FLUID
        wfl = active_kind == FLOOR
        dh_dep = dep = rows_wf = None
        if np.any(wf):
            dh_w = d_h[np.searchsorted(fluid_pos, win_red[~cav][wf])]
            dep = np.unique(dh_w.indices)
            dh_dep = dh_w[:, dep]
            rows_wf = np.flatnonzero(wf)

        def dense_block() -> FloatArray:
            dense = np.empty((active_kind.size, win_red.size))
            if dh_dep is not None and dep is not None:
                for first in range(0, window.size, _DENSE_BLOCK):
                    cols = slice(first, first + _DENSE_BLOCK)
                    dense[rows_wf, cols] = dh_dep @ self._dense_elastic(dep, columns[cols])
            if np.any(wfl):
                blk = self._dense_elastic(window[~cav][wfl], columns)
                blk[np.arange(blk.shape[0]), np.flatnonzero(wfl)] -= prob.d00  # own column: same order
                dense[wfl] = blk
            return dense

        # the dense block on the helper thread while the sparse part is factorised here
        dense_future = start(dense_block)
        return _SchurPreconditioner(
            lin.local_jacobian(),
            win_red,
            cav,
            dense_future,
            np.flatnonzero(it.kind == CAVITATED),
            self.interior.size,
            exact_border=False,  # GMRES on the merit-scaled rows restores them in ~0.1 iterations
            far_field=self._far_field(it, win_red),
            dense_split=True,
        )

    def _far_field(self, it: _Iterate, win_red: np.ndarray) -> tuple[FloatArray, np.ndarray] | None:
        """Return (row scale, elimination rank) of the reduced nodes for the far-field Cholesky.

        Outside the window the local Jacobian keeps dr/dP alone, -diag(sin theta) times a
        symmetric positive definite matrix on fluid rows (:mod:`hipwear.cholesky`); a floor row
        there (H - H0: diagonal only) would break the symmetry, so then None (sparse LU).
        """
        outside = np.ones(self.interior.size, dtype=bool)
        outside[win_red] = False
        if np.any(it.kind[outside] == FLOOR):
            return None
        if self._far is None:
            rank = grid_elimination_rank(self.n - 2, self.n - 2)  # interior nodes in reduced order
            self._far = (self.prob.operator.poiseuille_row_scale[self.interior // self.n], rank)
        return self._far

    def _apply_jacobian(self, lin: _Linearisation, v: FloatArray) -> FloatArray:
        """Return J v (unscaled rows) for the Jacobian ``lin``: the triplets plus d_h times the FFT."""
        prob = self.prob
        m = self.interior.size
        dp_full = np.zeros(self.n * self.n)
        dp_full[self.interior] = v[:m]
        dx = v[m:]
        dh = prob.deformation(dp_full.reshape(self.n, self.n)).ravel() - prob.rigid_shape @ dx
        out = np.zeros(m + 3)
        np.add.at(out, lin.rows_red, lin.vals * v[lin.cols_red])
        out[lin.fluid_pos] += lin.d_h @ dh
        out[lin.cav_pos] = v[lin.cav_pos]
        out[lin.floor_pos] = dh[self.interior[lin.floor_pos]]
        out[m:] = lin.load_rows @ v[:m]
        return out

    def reference_merit(self) -> float:
        """Return the scaled residual of the cold (Hertzian) start at full speed: the scale of ``tol``.

        Convergence is measured against this fixed scale, not against each solve's own start, so
        a warm start that begins converged stops at once and the reported reduction is always
        "from a cold start" (issue 2, acceptance 5).  With a :class:`SolveMemory`, the scale
        computed in the first cycle serves the same step of the later cycles (same load, angular
        velocity and time step; only the squeeze term's previous film differs, by the
        cycle-to-cycle change).
        """
        if self._reference is None and self._memory is not None:
            self._reference = self._memory.reference(self._key)
        if self._reference is None:
            prob = self.prob
            factor = prob.operator.wedge_factor
            prob.operator.wedge_factor = 1.0
            try:
                h_target = max(
                    _hamrock_dowson_central(prob) / prob.clearance, 2.0 * prob.h0 if prob.floor else 0.0
                )
                pressure, ecc = _hertz_start(prob, h_target)
                sigma = _row_scaling(prob, pressure, prob.film(pressure, ecc))
                self._reference = self.evaluate(pressure, ecc, sigma).merit
            finally:
                prob.operator.wedge_factor = factor
            if self._memory is not None:
                self._memory.store_reference(self._key, self._reference)
        return self._reference

    def row_residual(self, it: _Iterate) -> FloatArray:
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
        prob = self.prob
        return float(np.linalg.norm(prob.w_target) / (2 * np.pi) * 10.0)


class _SchurPreconditioner:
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
        Elastic block of the non-cavitated window rows over all window columns; a future
        (:func:`hipwear._parallel.start`: computed on the helper thread) is waited for only
        after the sparse part is factorised.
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
        blocks = _split_blocks(sp.csr_matrix(jac), f, z, c)
        self.a_fc = blocks.sparse(0, 2, (f.size, c.size))
        self.a_zc = blocks.sparse(1, 2, (z.size, c.size))
        a_zf = blocks.sparse(1, 0, (z.size, f.size))
        self.lu_ff: Any = None
        if far_field is not None:
            row_scale, rank = far_field
            try:
                self.lu_ff = ScaledSymmetricSolver(*blocks.triplets(0, 0), row_scale[f], rank[f])
            except np.linalg.LinAlgError:  # not symmetric positive definite after all: LU
                self.lu_ff = None
        if self.lu_ff is None:
            # minimum degree on A + A^T: the fluid rows are 5-point stencils, nearly symmetric in
            # structure (fewer fill-ins and a faster factorisation than COLAMD)
            self.lu_ff = spl.splu(
                blocks.sparse(0, 0, (f.size, f.size)).tocsc(),
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.1,
                options={"SymmetricMode": True},
            )
        nz_cols = blocks.columns(0, 1)
        if not exact_border:
            # keep the eccentricity columns exact, drop the window-border couplings (GMRES restores
            # them): one RHS per border node would cost more than the rest of the build
            nz_cols = nz_cols[nz_cols >= n_w]
        self.nz_cols = nz_cols
        y = np.zeros((f.size, 0))
        if nz_cols.size:
            y = self.lu_ff.solve(blocks.dense_columns(0, 1, f.size, nz_cols))
        self.y = y
        if not isinstance(dense, np.ndarray):
            dense = dense.result()  # computed on the helper thread meanwhile
        if dense_split:
            dense_keep, self.dense_zc = dense[:, :n_w], np.ascontiguousarray(dense[:, n_w:])
        else:
            dense_keep, self.dense_zc = dense[:, keep], np.ascontiguousarray(dense[:, cavitated])
        # a large complement is assembled and factorised in single precision (about twice as
        # fast; it only preconditions: GMRES on the exact double-precision Jacobian sets the
        # accuracy)
        self.single = z.size > _SINGLE_SCHUR_ABOVE
        schur = np.empty((z.size, z.size), dtype=np.float32 if self.single else float)
        schur[:n_w, :n_w] = dense_keep
        schur[:n_w, n_w:] = 0.0
        schur[n_w:] = 0.0
        zz_rows, zz_cols, zz_vals = blocks.triplets(1, 1)
        schur[zz_rows, zz_cols] += zz_vals  # positions are unique (duplicates summed)
        if nz_cols.size:
            schur[:, nz_cols] -= a_zf @ y
        self.a_zf = a_zf
        self.n_w = n_w
        self.lu_s = sla.lu_factor(schur, check_finite=False, overwrite_a=True)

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
        b = np.asarray(b).ravel()
        xc = b[self.c]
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


class _Blocks:
    """Entries of a sparse matrix sorted into the blocks of a partition of its rows and columns."""

    def __init__(
        self, group_row: np.ndarray, group_col: np.ndarray, row: np.ndarray, col: np.ndarray, val: FloatArray
    ) -> None:
        self.group_row, self.group_col = group_row, group_col
        self.row, self.col, self.val = row, col, val

    def _pick(self, gr: int, gc: int) -> np.ndarray:
        return np.flatnonzero((self.group_row == gr) & (self.group_col == gc))

    def sparse(self, gr: int, gc: int, shape: tuple[int, int]) -> sp.csr_matrix:
        """Block (gr, gc) as CSR (positions within the groups)."""
        k = self._pick(gr, gc)
        row = self.row[k]
        if row.size > 1 and np.any(row[1:] < row[:-1]):  # groups not in increasing order
            return sp.csr_matrix((self.val[k], (row, self.col[k])), shape=shape)
        indptr = np.zeros(shape[0] + 1, dtype=np.int64)
        np.cumsum(np.bincount(row, minlength=shape[0]), out=indptr[1:])
        return sp.csr_matrix((self.val[k], self.col[k], indptr), shape=shape)

    def triplets(self, gr: int, gc: int) -> tuple[np.ndarray, np.ndarray, FloatArray]:
        """Block (gr, gc) as (rows, columns, values), positions within the groups."""
        k = self._pick(gr, gc)
        return self.row[k], self.col[k], self.val[k]

    def columns(self, gr: int, gc: int) -> np.ndarray:
        """Sorted positions of the columns of block (gr, gc) that hold an entry."""
        return np.unique(self.col[self._pick(gr, gc)])

    def dense_columns(self, gr: int, gc: int, n_rows: int, cols: np.ndarray) -> FloatArray:
        """Columns ``cols`` (sorted positions) of block (gr, gc) as a dense (n_rows, cols.size) array."""
        k = self._pick(gr, gc)
        k = k[np.isin(self.col[k], cols)]
        out = np.zeros((n_rows, cols.size))
        out[self.row[k], np.searchsorted(cols, self.col[k])] = self.val[k]
        return out


def _split_blocks(jac: sp.csr_matrix, *groups: np.ndarray) -> _Blocks:
    """Sort the entries of ``jac`` by the groups (index arrays partitioning rows and columns) they join.

    One vectorised pass over the entries instead of a fancy-indexed slice per block.
    """
    jac.sum_duplicates()
    size = jac.shape[0]
    group = np.full(size, -1, dtype=np.int64)
    pos = np.zeros(size, dtype=np.int64)
    for g, idx in enumerate(groups):
        group[idx] = g
        pos[idx] = np.arange(idx.size)
    row = np.repeat(np.arange(size), np.diff(jac.indptr))
    col = jac.indices
    return _Blocks(group[row], group[col], pos[row], pos[col], jac.data)


def _hertz_start(prob: SteadyProblem, film_target: float) -> tuple[FloatArray, FloatArray]:
    """Return a Hertzian pressure (R', E', model.md 10.4) and an eccentricity giving min H = film_target."""
    u_f = prob.load / float(np.linalg.norm(prob.load))
    gamma_a = min(_hertz(prob)["half_angle_rad"], 1.2)
    cos_g = np.tensordot(u_f, prob.grid.r_hat, axes=1)
    gamma = np.arccos(np.clip(cos_g, -1.0, 1.0))
    p = np.where(gamma < gamma_a, np.sqrt(np.clip(1.0 - (gamma / gamma_a) ** 2, 0.0, None)), 0.0)
    p[[0, -1], :] = 0.0
    p[:, [0, -1]] = 0.0
    w = prob.load_of(p)
    pressure = p * float(np.dot(prob.w_target, u_f) / np.dot(w, u_f))
    dl = prob.deformation(pressure) + prob.extra_film
    mask = cos_g > 0.2
    s = float(np.min((1.0 + dl[mask] - film_target) / cos_g[mask]))
    return pressure, s * u_f


def _hertz(prob: SteadyProblem) -> dict[str, float]:
    """Return the Hertz contact of the equivalent ball on a plane for ``prob`` (model.md 6.5)."""
    geo = prob.params.geometry
    return hertz_ball_in_socket(
        geo.head_radius_m,
        geo.cup_radius_m,
        prob.params.material.equivalent_modulus_pa,
        float(np.linalg.norm(prob.load)),
    )


def _hamrock_dowson_central(prob: SteadyProblem) -> float:
    """Return the Hamrock-Dowson isoviscous-elastic central film estimate (m), model.md 10.4.

    The entrainment speed is floored at 1 um/s so a start without rotation (pure squeeze) still
    gets a finite target film.
    """
    geo = prob.params.geometry
    omega = max(float(np.linalg.norm(prob.omega)), 2e-6 / geo.head_radius_m)
    return hamrock_dowson(
        geo.head_radius_m,
        geo.cup_radius_m,
        prob.params.material.equivalent_modulus_pa,
        prob.viscosity,
        omega,
        float(np.linalg.norm(prob.load)),
    )["h_central_m"]


def _window(prob: SteadyProblem, it: _Iterate, interior_mask: np.ndarray) -> np.ndarray:
    """Return flat indices of the dense-elastic window: the pressurised contact, dilated."""
    n = prob.grid.n
    p = it.pressure
    core = p > _WINDOW_PRESSURE * float(p.max()) if p.max() > 0 else np.zeros_like(p, dtype=bool)
    core |= it.film < 4.0 * prob.h0 if prob.floor else False
    margin = max(2, n // _WINDOW_MARGIN_DIV)
    win = _dilate(core, margin) & interior_mask
    return np.flatnonzero(win.ravel())


def _dilate(mask: np.ndarray, steps: int) -> np.ndarray:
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


def _newton(
    prob: SteadyProblem,
    pressure: FloatArray,
    ecc: FloatArray,
    *,
    tol: float,
    load_tol: float,
    max_iter: int,
    solver: _NewtonSolver,
) -> tuple[_Iterate, bool, float, int]:
    """Run damped semismooth Newton from (pressure, ecc); return (iterate, converged, merit0, iterations)."""
    n = prob.grid.n
    interior_mask = np.zeros((n, n), dtype=bool)
    interior_mask[1:-1, 1:-1] = True
    film = prob.film(pressure, ecc)
    sigma = _row_scaling(prob, pressure, film)
    it = solver.evaluate(pressure, ecc, sigma, film=film)
    merit0 = it.merit
    solver.history = [1.0]
    window = _window(prob, it, interior_mask)
    for k in range(1, max_iter + 1):
        # the window only grows (a moving window would force preconditioner rebuilds)
        core = _window(prob, it, interior_mask)
        if not np.all(np.isin(core, window)):
            window = np.union1d(window, core)
        rtol = _forcing(it.merit, tol * solver.reference_merit())
        dp, dx = solver.newton_direction(it, window, rtol=rtol, sigma=sigma)
        # trust region: the linearised film change may not exceed half the film anywhere, so a
        # step cannot jump past the floor onto the fully floored branch (a spurious solution)
        dh = prob.deformation(dp)[1:-1, 1:-1] - np.tensordot(dx, prob.grid.r_hat[:, 1:-1, 1:-1], axes=1)
        rel = float(np.max(np.abs(dh) / np.maximum(it.film[1:-1, 1:-1], prob.h0 if prob.floor else 1e-12)))
        alpha = min(1.0, _MAX_FILM_CHANGE / rel) if rel > 0 else 1.0
        best = None
        for _ in range(12):
            p_new = np.maximum(it.pressure + alpha * dp, 0.0)
            x_new = it.ecc + alpha * dx
            trial = solver.evaluate(p_new, x_new, sigma)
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
        sigma = _row_scaling(prob, it.pressure, it.film)
        it = solver.rescore(it, sigma)
        solver.history.append(it.merit / merit0)
        log.debug(
            "newton %d alpha %.3g merit %.3e load %.2e",
            k,
            alpha,
            it.merit / merit0,
            float(np.abs(it.load_err).max()),
        )
        if it.merit <= tol * solver.reference_merit() and float(np.linalg.norm(it.load_err)) <= load_tol:
            return it, True, merit0, k
    return it, False, merit0, max_iter


def _forcing(merit: float, target: float) -> float:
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


def node_kinds(
    prob: SteadyProblem, pressure: FloatArray, film: FloatArray, residual: FloatArray, sigma: FloatArray
) -> tuple[np.ndarray, FloatArray]:
    """Return the kind (FLUID, CAVITATED, FLOOR) and complementarity value of each interior node.

    phi = min(P, -sigma r, (H - h0)/D00) (the last only with the floor), model.md 3.2 and 2;
    the kind is the argmin.  ``residual`` is r (minus any FAS right-hand side), ``sigma`` the row
    scaling (:func:`_row_scaling`); both full-grid fields but ``sigma`` (interior nodes).  The
    Newton merit and the multigrid's FAS defect use this one rule.
    """
    interior = prob.interior
    kind = np.empty(interior.size, dtype=np.int64)
    phi = np.empty(interior.size)
    reynolds_kernels.complementarity(
        np.ascontiguousarray(pressure).ravel(),
        np.ascontiguousarray(residual).ravel(),
        np.ascontiguousarray(film).ravel(),
        np.ascontiguousarray(sigma, dtype=float),
        interior,
        float(prob.h0),
        float(prob.d00),
        bool(prob.floor),
        kind,
        phi,
    )
    return kind, phi


def _row_scaling(prob: SteadyProblem, pressure: FloatArray, film: FloatArray) -> FloatArray:
    """Return sigma = 1/|dr_ii/dP_ii| including the elastic self-term (model.md 3.3, semi-system)."""
    diag = prob.operator.jacobian_diagonal(pressure, film, prob.interior, prob.d00)
    return 1.0 / np.maximum(np.abs(diag), 1e-300)


def solve_steady(
    params: HipParams,
    point: OperatingPoint | None = None,
    *,
    load: Any = None,
    omega: Any = None,
    kernel: Any = None,
    problem: SteadyProblem | None = None,
    initial: SteadyResult | None = None,
) -> SteadyResult:
    """Solve the steady EHL problem of the ball-in-socket joint.

    Parameters
    ----------
    params : HipParams
        Bearing, lubricant and numerics (grid, kernel, floor, tolerances).
    point : OperatingPoint, optional
        Vertical load (N, along +y) and flexion-extension angular velocity (rad/s, about x).
    load, omega : array_like, shape (3,), optional
        Full force (N) and angular-velocity (rad/s) vectors in the cup frame, instead of ``point``.
    kernel : object, optional
        Prebuilt elastic kernel (reused across solves).
    problem : SteadyProblem, optional
        Prebuilt problem (overrides the others; its kernel and operator are reused).
    initial : SteadyResult, optional
        Warm start (any grid of the same domain; interpolated).  Without it the solve starts cold:
        continuation in eta*omega on grids up to 65 nodes, grid sequencing from the next coarser
        grid above (model.md 11).

    Returns
    -------
    SteadyResult

    Raises
    ------
    InvalidParameterError
        Bad input (message names the parameter, range and unit).
    FilmCollapseError
        Without the floor, the film reached zero: no discrete film solution (model.md 11 item 2).
    ConvergenceError
        Newton did not converge; the last iterate is attached as ``.result``.

    Examples
    --------
    >>> from hipwear import get_preset, OperatingPoint, solve_steady
    >>> p = get_preset("head28"); p.numerics.grid = 33
    >>> r = solve_steady(p, OperatingPoint(load=3000, omega=2.0))
    >>> r.converged and r.load_error < 1e-4
    True
    """
    if problem is None:
        if point is None and (load is None or omega is None):
            point = OperatingPoint()
        if point is not None:
            load = np.array([0.0, point.load, 0.0])
            omega = np.array([point.omega, 0.0, 0.0])
        problem = SteadyProblem(params, np.asarray(load, float), np.asarray(omega, float), kernel=kernel)
    prob = problem
    t0 = time.perf_counter()
    solver = _NewtonSolver(prob)
    cycles = 0
    if _use_multigrid(prob):
        start = initial if initial is not None else _coarse_solution(prob, _FMG_START_TOLERANCE, "multigrid")
        if initial is None:
            solver.work += int(start.work_units * ((start.grid.n - 1) / (prob.grid.n - 1)) ** 2)
        it, converged, iterations, cycles, reached = _multigrid(prob, solver, start)
    elif initial is not None:
        pressure, ecc = _prolong(initial, prob)
        it, converged, iterations, reached = _newton_then_continuation(prob, solver, pressure, ecc)
    elif prob.grid.n > SEQUENCE_ABOVE:
        coarse = _coarse_solution(prob)
        pressure, ecc = _prolong(coarse, prob)
        solver.work += int(coarse.work_units * ((coarse.grid.n - 1) / (prob.grid.n - 1)) ** 2)
        it, converged, iterations, reached = _newton_then_continuation(
            prob, solver, pressure, ecc, f"the {coarse.grid.n}-node solution (grid sequencing)"
        )
    else:
        it, converged, _, iterations, reached = _continuation(prob, solver)
    seconds = time.perf_counter() - t0
    reduction = it.merit / solver.reference_merit()
    result = _to_result(
        prob, it, converged, reduction, iterations, solver.work, seconds, solver.history, cycles
    )
    h_min = float(it.film[1:-1, 1:-1].min())
    h_target = _hamrock_dowson_central(prob) / prob.clearance
    if not prob.floor and (h_min <= 0.0 or (not converged and h_min < 0.1 * h_target)):
        raise FilmCollapseError(
            f"the film reaches zero on the {prob.grid.n}-node grid without the boundary-film floor: "
            + (
                f"the solution branch ends at {reached:.3g} times the requested eta*omega"
                if math.isfinite(reached)
                else f"no film solution even at {_START_SPEED_FACTOR:g} times the requested eta*omega"
            )
            + f" (h_min = {h_min * prob.clearance * 1e9:.2f} nm); no discrete film solution exists here "
            "(model.md 11 item 2): use the floor or a finer grid",
            result,
        )
    if not converged:
        raise ConvergenceError(
            f"steady EHL did not converge in {iterations} Newton iterations: residual reduction "
            f"{reduction:.2e}, load error {float(np.linalg.norm(it.load_err)):.2e}",
            result,
        )
    return result


def _newton_then_continuation(
    prob: SteadyProblem,
    solver: _NewtonSolver,
    pressure: FloatArray,
    ecc: FloatArray,
    start: str = "the start",
) -> tuple[_Iterate, bool, int, float]:
    """Newton from (P, X); where it fails, continuation in eta*omega from a cold start.

    Returns (iterate, converged, Newton iterations of both, reached speed factor).
    """
    it, converged, _, iterations = _newton(prob, pressure, ecc, **_newton_options(prob, solver))
    reached = 1.0
    if not converged:
        log.info("Newton from %s failed; continuation on %d nodes", start, prob.grid.n)
        it, converged, _, k, reached = _continuation(prob, solver)
        iterations += k
    return it, converged, iterations, reached


def _use_multigrid(prob: SteadyProblem) -> bool:
    """Return whether the FAS multigrid solves ``prob`` (asked for, steady, 2**k + 1 above 65 nodes)."""
    from .multigrid import COARSEST

    n = prob.grid.n
    choice = prob.params.numerics.solver
    return (
        (choice == "multigrid" or (choice == "auto" and n >= AUTO_MULTIGRID_FROM))
        and prob.operator.time_step is None
        and n > COARSEST
        and (n - 1) & (n - 2) == 0
        and prob.reynolds_rhs is None
    )


def _multigrid(
    prob: SteadyProblem, solver: _NewtonSolver, start: SteadyResult
) -> tuple[_Iterate, bool, int, int, float]:
    """FAS V-cycles from ``start`` (any grid), then Newton from the best cycle if they stall.

    Returns (iterate, converged, Newton iterations, cycles, reached speed factor).
    """
    from .multigrid import FASMultigrid

    pressure, ecc = _prolong(start, prob)
    options = _newton_options(prob, solver)
    if start.floor_fraction > _MULTIGRID_FLOOR_FRACTION:
        # mostly boundary film: a first-kind integral equation over the contact (as dry contact),
        # which the point smoother does not reduce (measured at 257 nodes, 1000 N, 0.5 rad/s, 94 %
        # of the load on 1530 floor nodes: the cycles stall at 0.45 and Newton needs 10 iterations
        # after them, 15.8 s against 8.5 s for Newton alone)
        it, converged, iterations, reached = _newton_then_continuation(prob, solver, pressure, ecc)
        return it, converged, iterations, 0, reached
    outcome = FASMultigrid(prob).solve(
        pressure, ecc, tol=options["tol"], load_tol=options["load_tol"], max_cycles=options["max_iter"]
    )
    solver.work += round(outcome.work_units)
    m0, best = outcome.merits[0], min(outcome.merits)
    history = [m / m0 for m in outcome.merits]
    log.info("FAS multigrid %s after %d cycles (merit %.2e)", outcome.reason, outcome.cycles, best)
    reached = 1.0
    if outcome.converged:
        film = prob.film(outcome.pressure, outcome.ecc)
        sigma = _row_scaling(prob, outcome.pressure, film)
        solver.history = history
        return (
            solver.evaluate(outcome.pressure, outcome.ecc, sigma, film=film),
            True,
            0,
            outcome.cycles,
            reached,
        )
    it, converged, _, iterations = _newton(prob, outcome.pressure, outcome.ecc, **options)
    # Newton's history is over its own start (the best cycle): rescale to the cycles' start
    solver.history = history + [h * best / m0 for h in solver.history[1:]]
    if not converged:
        it, converged, _, k, reached = _continuation(prob, solver)
        iterations += k
    return it, converged, iterations, outcome.cycles, reached


def _newton_options(prob: SteadyProblem, solver: _NewtonSolver) -> dict[str, Any]:
    num = prob.params.numerics
    return {
        "tol": num.tolerance,
        "load_tol": num.load_tolerance,
        "max_iter": num.max_iterations,
        "solver": solver,
    }


def _continuation(prob: SteadyProblem, solver: _NewtonSolver) -> tuple[_Iterate, bool, float, int, float]:
    """Cold start by continuation in eta*omega (model.md 10.7); returns (it, ok, merit0, iterations, reached).

    From a thick film (10x eta*omega) down to the physical speed, so the floor only catches the
    nodes the thinning film reaches (a fully floored contact is also a discrete solution, and a
    cold Newton start at full speed can land on it).  ``reached`` is the lowest speed factor solved.
    """
    options = _newton_options(prob, solver)
    h_target = max(_hamrock_dowson_central(prob) / prob.clearance, 2.0 * prob.h0 if prob.floor else 0.0)
    kappa = _START_SPEED_FACTOR
    prob.operator.wedge_factor = kappa
    pressure, ecc = _hertz_start(prob, h_target * kappa**0.65)
    try:
        it, converged, merit0, iterations = _newton(prob, pressure, ecc, **options)
        reached = kappa if converged else math.inf
        while converged and reached > 1.0:
            target = max(1.0, reached / _SPEED_STEP)
            good = it
            while True:
                prob.operator.wedge_factor = target
                trial, ok, _, k = _newton(prob, good.pressure, good.ecc, **options)
                iterations += k
                if ok:
                    it, reached = trial, target
                    log.debug(
                        "continuation: converged at %.4g x eta*omega, min H %.4g, floor nodes %d",
                        target,
                        float(it.film[1:-1, 1:-1].min()),
                        int(np.sum(it.kind == FLOOR)),
                    )
                    break
                if reached / target < _MIN_SPEED_STEP:
                    it, converged = trial, False
                    break
                target = math.sqrt(reached * target)
    finally:
        prob.operator.wedge_factor = 1.0
    if converged and reached > 1.0:
        converged = False
    return it, converged, merit0, iterations, reached


def _coarse_solution(
    prob: SteadyProblem, tolerance: float | None = None, solver: str | None = None
) -> SteadyResult:
    """Solve the same problem on the grid with half the intervals, floor on (grid sequencing).

    The floor keeps the coarse problem solvable where its branch would end (model.md 11 item 2;
    the fold moves to lower speeds on finer grids); the fine level then removes it if asked.
    ``tolerance`` overrides ``Numerics.tolerance`` of the coarse solve and ``solver`` its
    ``Numerics.solver`` (the multigrid's full-multigrid start: the coarse solution only has to be
    accurate to its discretisation error, and the cycles reach that fastest).
    """
    params = HipParams.from_dict(prob.params.to_dict())
    params.numerics.floor = True
    if tolerance is not None:
        params.numerics.tolerance = max(tolerance, params.numerics.tolerance)
    if solver is not None:
        params.numerics.solver = solver
    coarse = SteadyProblem(params, prob.load, prob.omega, grid_nodes=(prob.grid.n - 1) // 2 + 1)
    coarse.extra_film = _restrict(prob.extra_film)
    return solve_steady(params, problem=coarse)


def _restrict(field_: FloatArray) -> FloatArray:
    return np.ascontiguousarray(field_[::2, ::2])


def interpolate_field(src: CupGrid, values: Any, dst: CupGrid) -> FloatArray:
    """Return a field on grid ``src`` bilinearly interpolated onto grid ``dst`` (same domain)."""
    from scipy.interpolate import RegularGridInterpolator

    interp = RegularGridInterpolator((src.theta, src.phi - src.inclination), np.asarray(values))
    th, ph = np.meshgrid(dst.theta, dst.phi - dst.inclination, indexing="ij")
    return np.asarray(interp(np.stack([th, ph], axis=-1)))


def admissible_pressure(pressure: Any) -> FloatArray:
    """Return a copy of ``pressure`` with p = 0 on the domain edges and p >= 0 (model.md 3.2)."""
    out = np.maximum(np.asarray(pressure, dtype=float), 0.0)
    out[[0, -1], :] = 0.0
    out[:, [0, -1]] = 0.0
    return out


def _prolong(initial: SteadyResult, prob: SteadyProblem) -> tuple[FloatArray, FloatArray]:
    """Interpolate a solution (any grid of the same domain) to ``prob``'s grid, dimensionless."""
    src = initial.grid
    dst = prob.grid
    values = initial.pressure if src.n == dst.n else interpolate_field(src, initial.pressure, dst)
    pressure = admissible_pressure(values) / prob.p_scale
    ecc = np.asarray(initial.eccentricity_m, dtype=float) / prob.clearance
    if src.n != dst.n:
        # nm films on um deformations: the interpolated pressure deforms the fine grid slightly
        # differently, so re-seat the head along the load to keep the coarse central film
        u_f = prob.load / np.linalg.norm(prob.load)
        i, j = dst.nearest_node(prob.load)
        film_c = prob.film(pressure, ecc)[i, j]
        ecc = ecc + u_f * (film_c - initial.h_central_m / prob.clearance) / float(u_f @ dst.r_hat[:, i, j])
    return pressure, ecc


def _to_result(
    prob: SteadyProblem,
    it: _Iterate,
    converged: bool,
    reduction: float,
    iterations: int,
    work: int,
    seconds: float,
    history: list[float],
    cycles: int = 0,
) -> SteadyResult:
    c = prob.clearance
    pressure = it.pressure * prob.p_scale
    film = it.film * c
    # H = rigid + Dl + extra film (SteadyProblem.film): Dl without another FFT
    deformation = (it.film - prob.rigid_film(it.ecc) - prob.extra_film) * c
    i, j = prob.grid.nearest_node(prob.load)
    interior = np.zeros(prob.grid.shape, dtype=bool)
    interior[1:-1, 1:-1] = True
    floor_mask = np.zeros(prob.grid.shape, dtype=bool)
    floor_mask.ravel()[prob.interior[it.kind == FLOOR]] = True
    w_total = float(np.dot(prob.load_of(it.pressure), prob.w_target) / np.linalg.norm(prob.w_target))
    w_floor = float(
        np.dot(prob.load_of(np.where(floor_mask, it.pressure, 0.0)), prob.w_target)
        / np.linalg.norm(prob.w_target)
    )
    for arr in (pressure, film, deformation):
        arr.setflags(write=False)
    return SteadyResult(
        grid=prob.grid,
        pressure=pressure,
        film=film,
        deformation=deformation,
        h_min_m=float(film[interior].min()),
        h_central_m=float(film[i, j]),
        p_max_pa=float(pressure.max()),
        eccentricity_m=it.ecc * c,
        load_error=float(np.linalg.norm(it.load_err)),
        floor_fraction=w_floor / w_total if w_total > 0 else 0.0,
        residual_reduction=reduction,
        iterations=iterations,
        work_units=work,
        seconds=seconds,
        converged=converged,
        kernel=prob.kernel_name,
        n_floor_nodes=int(floor_mask.sum()),
        history=tuple(history),
        multigrid_cycles=cycles,
    )
