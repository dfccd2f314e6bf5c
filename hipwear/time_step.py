"""One backward-Euler time step of the transient EHL problem, and its warm start (model.md 3.3, 11).

:func:`solve_transient_step` solves the full system of :mod:`hipwear.ehl` at one time level:
Reynolds with the backward-Euler squeeze term 12 sin^2(theta) (H^n - H^{n-1}) / DT (DT = Dt in
s, omega_0 = 1 rad/s), p >= 0, the boundary-film floor and the 3-D load balance, where H^{n-1}
is the converged film of the previous step.  :func:`prescribed_state` gives a march a start that
is not a steady solution (pure squeeze).

Warm start (:func:`corrected_guess`, used by :class:`hipwear.transient.CycleSolver`): the same
step of the previous cycle, corrected by how much the step before it has changed since that
cycle: step k starts from ``P_k^old + (P_{k-1} - P_{k-1}^old)`` (clipped to p >= 0; a node
cavitated in ``P_k^old`` turns fluid only where the change exceeds 1e-3 of its p_max, so that
noise does not flip the cavitation boundary of a periodic cycle) and
``e_k^old + (e_{k-1} - e_{k-1}^old)``.  After a wear update the whole cycle moves with the new
geometry, and the uncorrected guess pays for it at every step (Head 28, 65 nodes, updates 2-4
of a run: 526-574 Newton iterations in the first cycle after an update against 258-266
corrected, 12.3 s against 6.0 s; the second cycle 177-183 against 137-145).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Any

import numpy as np

from .ehl import SteadyProblem, SteadyResult, admissible_pressure, solve_steady
from .errors import ConvergenceError, InvalidParameterError

__all__ = ["corrected_guess", "prescribed_state", "solve_transient_step"]

log = logging.getLogger(__name__)

_NEW_FLUID = 1e-3  # corrected_guess: a cavitated guess node turns fluid above this share of p_max


def prescribed_state(problem: SteadyProblem, eccentricity_m: Any, pressure_pa: Any = None) -> SteadyResult:
    """Return a prescribed (unsolved) state as a :class:`SteadyResult` on ``problem``'s grid.

    The start of a transient march that cannot begin from a steady solution, e.g. pure squeeze
    (no rotation, no entrainment: the only steady state is the contact carried by the floor at
    h_0, or no film at all without the floor).  Its film is
    H = 1 - X.r_hat + Dl(P) + extra film; ``converged`` is False and ``load_error`` is that of P.

    Parameters
    ----------
    problem : SteadyProblem
        The problem the state belongs to (grid, scales, kernel, operating point).
    eccentricity_m : array_like, shape (3,)
        Head-centre position e (m).
    pressure_pa : array_like, shape (n, n), optional
        Pressure (Pa); zero when omitted.
    """
    grid = problem.grid
    ecc = np.asarray(eccentricity_m, dtype=float).reshape(3) / problem.clearance
    p_si = np.zeros(grid.shape) if pressure_pa is None else np.array(pressure_pa, dtype=float)
    if p_si.shape != grid.shape:
        raise InvalidParameterError(f"pressure_pa must have shape {grid.shape}, got {p_si.shape}")
    pressure = p_si / problem.p_scale
    film = problem.film(pressure, ecc)
    load_err = float(np.linalg.norm(problem.load_of(pressure) - problem.w_target))
    i, j = grid.nearest_node(problem.load)
    return SteadyResult(
        grid=grid,
        pressure=p_si,
        film=film * problem.clearance,
        deformation=problem.deformation(pressure) * problem.clearance,
        h_min_m=float(film[1:-1, 1:-1].min()) * problem.clearance,
        h_central_m=float(film[i, j]) * problem.clearance,
        p_max_pa=float(p_si.max()),
        eccentricity_m=ecc * problem.clearance,
        load_error=load_err / float(np.linalg.norm(problem.w_target)),
        floor_fraction=0.0,
        residual_reduction=math.nan,
        iterations=0,
        work_units=0,
        seconds=0.0,
        converged=False,
        kernel=problem.kernel_name,
        n_floor_nodes=0,
    )


def corrected_guess(guess: SteadyResult, before: SteadyResult, solved: SteadyResult) -> SteadyResult:
    """Return ``guess`` moved by the change ``solved - before`` of the step before it (module docstring).

    Parameters
    ----------
    guess : SteadyResult
        Step k of the previous cycle (the warm start to correct).
    before, solved : SteadyResult
        Step k-1 of the previous cycle and of the current one.

    Returns
    -------
    SteadyResult
        ``guess`` with pressure ``max(P_k + P_{k-1}' - P_{k-1}, 0)`` (0 on the edges, Pa; 0 at
        the nodes where ``P_k`` is 0 unless the change there exceeds ``_NEW_FLUID`` max P_k) and
        eccentricity ``e_k + e_{k-1}' - e_{k-1}`` (m); only these two are read by a warm start.
        ``guess`` itself where the three are not on one grid (the coarse cycle's steps that start
        the first fine cycle of a grid-sequenced cold start: :func:`solve_steady` interpolates
        them) or where nothing changed (``before is solved``).
    """
    if before is solved or not (guess.grid.n == before.grid.n == solved.grid.n):
        return guess
    p_guess = np.asarray(guess.pressure)
    change = np.asarray(solved.pressure) - np.asarray(before.pressure)
    grows = (p_guess > 0.0) | (change > _NEW_FLUID * float(p_guess.max()))
    pressure = admissible_pressure(np.where(grows, p_guess + change, 0.0))
    ecc = np.asarray(guess.eccentricity_m) + (
        np.asarray(solved.eccentricity_m) - np.asarray(before.eccentricity_m)
    )
    return replace(guess, pressure=pressure, eccentricity_m=ecc)


def solve_transient_step(
    problem: SteadyProblem,
    previous: SteadyResult,
    load: Any,
    omega: Any,
    time_step: float,
    initial: SteadyResult | None = None,
    *,
    fallback: SteadyResult | None = None,
) -> SteadyResult:
    """Solve one backward-Euler time step from the converged (or prescribed) state ``previous``.

    Parameters
    ----------
    problem : SteadyProblem
        Built problem on the grid of ``previous``; moved to (load, omega, time_step).
    previous : SteadyResult
        State at the previous time level; its film is the H^{n-1} of the squeeze term.
    load, omega : array_like, shape (3,)
        Force on the head (N) and angular velocity (rad/s) at the new time level.
    time_step : float
        Dt (s).
    initial : SteadyResult, optional
        Warm start; ``previous`` when omitted.  If Newton fails from ``initial`` the step is
        retried from ``previous`` before the error propagates.
    fallback : SteadyResult, optional
        A second start, tried where Newton fails from the first before the continuation
        (``solve_steady``'s ``fallback``; the cold march passes its previous step here when it
        starts from an extrapolation, :mod:`hipwear.transient`).

    Raises
    ------
    ConvergenceError
        The step did not converge (from either start).
    """
    problem.set_operating_point(load, omega, time_step)
    problem.film_old = np.asarray(previous.film) / problem.clearance
    start = previous if initial is None else initial
    try:
        return solve_steady(problem.params, problem=problem, initial=start, fallback=fallback)
    except ConvergenceError:
        if start is previous or fallback is previous:
            raise  # Newton from previous was tried
        log.info("warm start from the previous cycle failed; retrying from the previous step")
        return solve_steady(problem.params, problem=problem, initial=previous)
