"""Steady elastohydrodynamic solve of the ball-in-socket joint (model.md sections 2-5, 11).

:func:`solve_steady` is the entry point: it assembles (or takes) a
:class:`~hipwear.steady_problem.SteadyProblem` (the semismooth complementarity system of
model.md 3.2 and 2, closed by the 3-D load balance, section 4) and solves it

* by damped semismooth Newton (:mod:`hipwear.newton`, preconditioned GMRES on the exact
  Jacobian: :mod:`hipwear.preconditioners`, :mod:`hipwear.schur`) from a warm start, a coarser
  grid's solution (grid sequencing above 65 nodes) or, cold, by continuation in eta*omega from a
  thick film; or
* by FAS multigrid V-cycles (:mod:`hipwear.multigrid`; ``Numerics.solver``, default ``auto``:
  from 257 nodes), with Newton as the fallback where the cycles stall.

Units: SI at the interface (:class:`~hipwear.steady_problem.SteadyResult`); dimensionless inside
(model.md section 5).  The names the rest of the package uses from the pieces are re-exported
here.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from .errors import ConvergenceError, FilmCollapseError
from .grid import CupGrid, FloatArray
from .newton import Iterate, NewtonSolver, damped_newton
from .params import HipParams, OperatingPoint
from .preconditioners import MEMORY_BUDGET_MB, MEMORY_GRID_LIMIT, SolveMemory
from .steady_problem import (
    CAVITATED,
    FLOOR,
    FLUID,
    SteadyProblem,
    SteadyResult,
    hamrock_dowson_central,
    hertz_start,
    node_kinds,
    row_scaling,
)

__all__ = [
    "CAVITATED",
    "FLOOR",
    "FLUID",
    "MEMORY_BUDGET_MB",
    "MEMORY_GRID_LIMIT",
    "SolveMemory",
    "SteadyProblem",
    "SteadyResult",
    "admissible_pressure",
    "interpolate_field",
    "node_kinds",
    "solve_steady",
]

log = logging.getLogger(__name__)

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


def solve_steady(
    params: HipParams,
    point: OperatingPoint | None = None,
    *,
    load: Any = None,
    omega: Any = None,
    kernel: Any = None,
    problem: SteadyProblem | None = None,
    initial: SteadyResult | None = None,
    fallback: SteadyResult | None = None,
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
    fallback : SteadyResult, optional
        A second warm start: where Newton fails from ``initial``, Newton from this before the
        continuation (:func:`~hipwear.time_step.solve_transient_step`).  Ignored without
        ``initial``.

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
    solver = NewtonSolver(prob)
    cycles = 0
    if _use_multigrid(prob):
        start = initial if initial is not None else _coarse_solution(prob, _FMG_START_TOLERANCE, "multigrid")
        if initial is None:
            solver.work += int(start.work_units * ((start.grid.n - 1) / (prob.grid.n - 1)) ** 2)
        it, converged, iterations, cycles, reached = _multigrid(prob, solver, start)
    elif initial is not None:
        pressure, ecc = _prolong(initial, prob)
        second = None if fallback is None else _prolong(fallback, prob)
        it, converged, iterations, reached = _newton_then_continuation(
            prob, solver, pressure, ecc, second=second
        )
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
    if not prob.floor and (
        h_min <= 0.0 or (not converged and h_min < 0.1 * hamrock_dowson_central(prob) / prob.clearance)
    ):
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
    solver: NewtonSolver,
    pressure: FloatArray,
    ecc: FloatArray,
    start: str = "the start",
    second: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[Iterate, bool, int, float]:
    """Newton from (P, X); where it fails, from ``second`` if given, then continuation in eta*omega.

    The continuation starts cold.  Returns (iterate, converged, Newton iterations of all, reached
    speed factor).
    """
    it, converged, _, iterations = damped_newton(prob, pressure, ecc, **_newton_options(prob, solver))
    reached = 1.0
    if not converged and second is not None:
        log.info("Newton from %s failed; Newton from the fallback start", start)
        it, converged, _, k = damped_newton(prob, *second, **_newton_options(prob, solver))
        iterations += k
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
    prob: SteadyProblem, solver: NewtonSolver, start: SteadyResult
) -> tuple[Iterate, bool, int, int, float]:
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
        sigma = row_scaling(prob, outcome.pressure, film)
        solver.history = history
        return (
            solver.evaluate(outcome.pressure, outcome.ecc, sigma, film=film),
            True,
            0,
            outcome.cycles,
            reached,
        )
    it, converged, _, iterations = damped_newton(prob, outcome.pressure, outcome.ecc, **options)
    # Newton's history is over its own start (the best cycle): rescale to the cycles' start
    solver.history = history + [h * best / m0 for h in solver.history[1:]]
    if not converged:
        it, converged, _, k, reached = _continuation(prob, solver)
        iterations += k
    return it, converged, iterations, outcome.cycles, reached


def _newton_options(prob: SteadyProblem, solver: NewtonSolver) -> dict[str, Any]:
    num = prob.params.numerics
    return {
        "tol": num.tolerance,
        "load_tol": num.load_tolerance,
        "max_iter": num.max_iterations,
        "solver": solver,
    }


def _continuation(prob: SteadyProblem, solver: NewtonSolver) -> tuple[Iterate, bool, float, int, float]:
    """Cold start by continuation in eta*omega (model.md 10.7); returns (it, ok, merit0, iterations, reached).

    From a thick film (10x eta*omega) down to the physical speed, so the floor only catches the
    nodes the thinning film reaches (a fully floored contact is also a discrete solution, and a
    cold Newton start at full speed can land on it).  ``reached`` is the lowest speed factor solved.
    """
    options = _newton_options(prob, solver)
    h_target = max(hamrock_dowson_central(prob) / prob.clearance, 2.0 * prob.h0 if prob.floor else 0.0)
    kappa = _START_SPEED_FACTOR
    prob.operator.wedge_factor = kappa
    pressure, ecc = hertz_start(prob, h_target * kappa**0.65)
    try:
        it, converged, merit0, iterations = damped_newton(prob, pressure, ecc, **options)
        reached = kappa if converged else math.inf
        while converged and reached > 1.0:
            target = max(1.0, reached / _SPEED_STEP)
            good = it
            while True:
                prob.operator.wedge_factor = target
                trial, ok, _, k = damped_newton(prob, good.pressure, good.ecc, **options)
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
    it: Iterate,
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
