"""Transient EHL over the gait cycle, repeated until periodic (model.md 3.3, 4, 8, 11 items 3-4).

One :class:`~hipwear.ehl.SteadyProblem` is built with the time step Dt = period / n_steps and
moved from step to step (:meth:`~hipwear.ehl.SteadyProblem.set_operating_point`; the elastic
kernel is built once).  Each step solves the full system of :mod:`hipwear.ehl`: Reynolds with the
backward-Euler squeeze term 12 sin^2(theta) (H^n - H^{n-1}) / DT (DT = Dt in s, omega_0 = 1 rad/s),
p >= 0, the boundary-film floor and the 3-D load balance.  H^{n-1} is the converged film of the
previous step.

Start-up (model.md 11 item 4): step 0 of the first cycle is the steady (no-squeeze) solution at
t = 0; every later step is transient, the first step of a cycle following the last of the one
before.  Warm start: the same step of the previous cycle once there is one (it is the closer
guess near periodicity), corrected by how much the step before it has changed since that cycle
(:func:`~hipwear.time_step.corrected_guess`).  In a cold cycle (none before it), from step 3 on
(after the steady step 0 and its start-up), the last two steps extrapolated: pressure and
eccentricity of step k-1 moved by their change from step k-2 (the same correction applied to
step k-1), with the previous step as the fallback where Newton fails from there, before
continuation in eta*omega (:func:`~hipwear.ehl.solve_steady`).  Measured (Head 28, 65 nodes,
the first cycle of a run): from the previous step, Newton stalled at steps 53-61 (toe-off, p_max
falling by about 3 MPa per step; steps of 1e-4 for 40 iterations, 0.25-0.3 s) and each step
fell back to continuation: the cycle took 5.4-6.7 s; from the extrapolation no step fails and
the cycle takes 2.1-2.6 s (the same films and pressures to the digits the log prints; Newton
iterations of the first update 873 against 1002).  The price: on 33 nodes with 10 or 20 steps
per cycle (Dt 0.1 and 0.05 s) the extrapolation overshoots (249 against 179 and 234 against
194 Newton iterations in the first update; a few tenths of a second there).  The previous step
alone as the start and the extrapolation as the fallback saves no time (the stalled Newton is
the cost), and the start with the lower merit was the previous step at steps 53-61.

Warm cycles begin in the swing phase: a run from ``initial`` marches each cycle from
``warm_start_step`` (the first step of the longest stretch at the smallest load; ProSim: step 62
of 100, 300 N), in the order s, ..., n - 1, 0, ..., s - 1, from the state of step s - 1.  After
a wear update the old film (or the film :class:`hipwear.Simulation` predicts for the new
geometry, ``start_film``) is the squeeze term's previous film of the first step; the start-up
transient this leaves decays by about e per 15 steps in stance and swing alike, and marched from
the swing it decays where the steps are cheap (a small contact) and has faded by the stance
phase, so the next cycle's stance steps start from warm starts that carry little of it (65
nodes, updates 2-7: that cycle's Newton iterations 114-120 against 131-138 from step 0, the
update 8 % faster).  The periodic solution does not depend on the phase the march starts from;
the cycle accepted at the 1 % tolerance does, within what that tolerance allows (Head 28, cup
volume: 1 MC at 65 nodes 0.0331108 mm^3 against 0.0331085 from step 0, and 0.0331019-0.0331020
for both with a 1e-4 periodicity tolerance; 33 nodes, 10 steps, 2 updates: 0.0088183 against
0.0088216, and 0.0088145 for both with 1e-5).

Grid sequencing: a cold start on a grid finer than 65 nodes first makes the cycle periodic on
the grid with half the intervals (recursively), then takes each of its steps, interpolated, as
the warm start of the same step of the first fine cycle, whose step 0 follows the coarse cycle's
last step interpolated (its film is the squeeze term's previous film; the fine grid's steady
start would leave a start-up transient that takes a cycle more to decay).  Started from the
previous step instead, the first fine steps must move the cavitation front across most of the
domain, one grid line per Newton iteration (129 nodes: 100+ iterations per step, 757 s cold).

Periodicity: cycle k is periodic when, at every step, h_min changes by less than
``periodic_tolerance`` (1 %) from cycle k-1.  Where h_min sits on the boundary-film floor in both
cycles (the usual case: the outlet side lobes touch the 20 nm floor at every step, model.md 11
item 2) h_min carries no information, so there the central film h_c must also change by less
than the tolerance.  A cycle is also periodic when it reproduces its own start: the film of
its last step differs from the film it started from (the step before its step 0) by less than
the tolerance at every node (:func:`~hipwear.cycle_records.state_defect`).  The march carries
only that film from step to step, so the next cycle would then repeat this one.  This saves
the cycle after a start-up transient: after a wear update the first cycle starts from the old
geometry's film and its first ~20 steps differ from the second cycle's by up to 6 % in h_c,
so the step-wise test needs a third cycle, while the second cycle ends within 0.2-0.4 % of
where it started (Head 28, 65 nodes: the third cycle then changed the wear per cycle by
0.03-0.08 %).

Split pass: with :attr:`CycleSolver.halves` set, the first pass of a warm run is marched in two
halves at once, the second from a predicted film (:mod:`hipwear.cycle_split`).

Rolling window: a cycle that is not periodic is not followed by a whole new cycle.  The march
goes on step by step, and after each step the last ``n_steps`` steps (this pass's so far, the
last pass's after them: one consecutive march over a period) are tested by the same state
rule: their end, this step's film, against the state they started from, the film of the same
step one pass before.  The first window that passes is the periodic cycle (its steps are what
the wear integrates and what the next run warm-starts from); a pass that reaches its end is a
whole cycle and is tested as above.  The start-up error decays along the march (about e per
15 steps, above), so a window usually passes well before the pass ends (65 nodes, early wear
updates: after 4-40 steps): Head 28, 65 nodes, updates 2-30 of a run (22 of them with a second
pass) 46.3 and 43.7 s against 59.7 and 57.1 s for whole second cycles (in-process alternating
pairs, session 23); the cup volume after 2 MC 0.0559152 mm^3 against 0.0559189 with whole
cycles and 0.0559149 with a 1e-3 tolerance.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import replace
from typing import Any

import numpy as np

from ._memory import limit_heap_growth, trim_heap
from ._parallel import single_thread
from .cycle_records import CycleRecord, CycleResult, periodicity_change, state_defect
from .cycle_split import HalfJob, HalfSolver, split_position
from .ehl import (
    MEMORY_BUDGET_MB,
    MEMORY_GRID_LIMIT,
    SEQUENCE_ABOVE,
    SolveMemory,
    SteadyProblem,
    SteadyResult,
    admissible_pressure,
    interpolate_field,
    solve_steady,
)
from .errors import ConvergenceError, InvalidParameterError
from .gait import GaitProfile
from .grid import CupGrid, FloatArray
from .params import HipParams
from .time_step import corrected_guess, prescribed_state, solve_transient_step

__all__ = [
    "CycleRecord",
    "CycleResult",
    "CycleSolver",
    "corrected_guess",
    "periodicity_change",
    "prescribed_state",
    "solve_transient_step",
    "swing_start",
]

log = logging.getLogger(__name__)

MIN_STEPS = 8
_MAX_HALVINGS = 3  # a failed step is retried as 2, then 4, then 8 sub-steps
# What the coarse periodic cycle of a grid-sequenced cold start may keep (MB).  Measured, cold
# 129-node cycle (the coarse stage of a 257-node run), loaded machine: peak resident memory
# 1.52 GB and 143 s with 768 MB, 1.91 GB and 123 s with 1536 MB (the default then).
COARSE_MEMORY_BUDGET_MB = 768.0

StepCallback = Callable[[int, int, SteadyResult], None]
GapFunction = Callable[[float], FloatArray]


def _step_index(name: str, value: Any, n_steps: int) -> int:
    """Return ``value`` as a step index in [0, n_steps), or raise a clear error naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < n_steps:
        raise InvalidParameterError(f"{name} = {value!r} must be a step index in [0, {n_steps})")
    return int(value)


def swing_start(load_magnitude: Any, within: float = 0.05) -> int:
    """Return the first step of the longest run of lightly loaded steps (the swing phase).

    Parameters
    ----------
    load_magnitude : array_like (n_steps,)
        |F| at each step (N).
    within : float
        A step is lightly loaded when |F| <= (1 + within) min |F|.  The runs wrap around the cycle
        end (ProSim: steps 62-99 and 0 at 300 N, so step 62).
    """
    f = np.asarray(load_magnitude, dtype=float)
    light = f <= (1.0 + within) * float(f.min())
    if light.all():
        return 0
    n = f.size
    best, best_len = 0, -1
    for k in range(n):
        if light[k] and not light[k - 1]:  # a run begins at k (k - 1 wraps to the last step)
            length = 0
            while length < n and light[(k + length) % n]:
                length += 1
            if length > best_len:
                best, best_len = k, length
    return best


class CycleSolver:
    """March the transient EHL problem over gait cycles until periodic (module docstring).

    Parameters
    ----------
    params : HipParams
        Bearing, lubricant and numerics (grid, kernel, floor, wedge scheme); copied.  The cup
        inclination is the preset's (45 deg).
    profile : GaitProfile
        Load and kinematics over one cycle (:func:`hipwear.gait.load_profile`).
    n_steps : int
        Time steps per cycle (>= 8; model.md 8: 100); Dt = period / n_steps.
    kinematics : {"exact", "fixed_axes"}
        Angular velocity from the Cardan angles (model.md 1.4).
    max_cycles : int
        Cycles computed at most (>= 2: periodicity compares two cycles).
    periodic_tolerance : float
        Relative step-wise change that counts as periodic (model.md 11 item 4: 1 %).
    step_tolerance, load_tolerance : float or None
        Newton tolerances of each step (residual relative to the cold-start residual, and
        |F - F_p|/|F|), replacing ``params.numerics.tolerance`` / ``load_tolerance``; None keeps
        the params' values.  Defaults 1e-6 and 1e-4: the films agree with a 1e-8 / 1e-6 solve to
        4 significant digits (33 nodes, measured), far inside the 1 % periodicity test, and the
        Newton stall a 1e-8 residual met at the 3 kN peak (248 iterations instead of 21) is
        avoided; the issue's load-error bound is 1e-3.
    settling_tolerance : float or None
        Step tolerance of the settling cycle: the first cycle of a :meth:`run` whose ``initial``
        comes from another geometry (``new_geometry=True``, after a wear update).  Its steps
        are only warm starts and the start state of the next cycle, and after an update it is
        not periodic (it carries the start-up transient of the changed gap).  The looser of this
        and the step tolerance is used; None: the step tolerance.  Default 1e-5, measured (Head
        28, 65 nodes, updates 2-7): the settling cycle 2.26-2.31 s against 2.74-2.93 s (215-216
        Newton iterations against 239-262), the next cycle's iterations unchanged, wear volumes
        within 4e-7 of those with 1e-6 (1e-4: within 3e-5).  When the settling cycle turns out
        periodic after all (an update that changed little), its wear, from steps solved to this
        tolerance, is the update's.
    warm_start_step : int or None
        The step a warm :meth:`run` (from ``initial``) begins its cycles with; None: the first
        step of the longest stretch at the smallest load (:func:`swing_start`; ProSim: step 62 of
        100, the start of the swing phase).  The start-up
        transient of a changed geometry (the old film is the squeeze term's previous film) then
        decays over the lightly loaded swing, where a step is cheap, and is gone by the stance
        phase (module docstring).
    max_step_iterations : int or None
        Newton iterations per attempt (replacing ``params.numerics.max_iterations``; None keeps
        it).  A warm-started step converges in 1-25 iterations; after this many the solver's own
        fallback (a cold start by continuation, :func:`~hipwear.ehl.solve_steady`) takes over
        sooner (65 nodes, first cycle: 1037 instead of 2637 iterations), and if that fails too the
        step is retried as two half steps (up to 8 sub-steps).
    kernel : object, optional
        Prebuilt elastic kernel for this grid (reused across solvers).
    callback : callable, optional
        ``callback(step_index, cycle_index, result)`` after every converged step (UI streaming).
    gap : callable, optional
        ``gap(t)`` -> ndarray (n, n): the extra gap opened by wear at time t (s) on the cup grid
        (m), d_c + d_h(Q(t)^T r_hat) of model.md section 2 (:meth:`hipwear.wear.WearState.depth_on_cup`);
        None: unworn surfaces.  May be replaced between runs (the wear driver does after every
        geometry update).
    memory_budget_mb : float or None
        Bound (MB) on the factorised preconditioners kept from one cycle for the same step of the
        next (:class:`~hipwear.ehl.SolveMemory`: a warm 129-node cycle then takes 50-75 % of the
        time, measured); 0 turns the reuse off.  None: ``MEMORY_BUDGET_MB`` (3072 MB) on grids up to
        129 nodes (a cycle of Head 28 needs 0.12 GB at 65, 1.6-1.9 GB at 129 late in a wear run),
        off above (about 8 GB at 257).  The memory is cleared at
        the start of every :meth:`run` unless it is asked to keep it (``keep_memory``).  The
        coarse cycle of a grid-sequenced cold start keeps at most ``COARSE_MEMORY_BUDGET_MB``
        (768 MB), which bounds the peak of a 257-node cold start.

    Attributes
    ----------
    halves : HalfSolver or None
        Where the second half of a warm run's first pass is solved (:mod:`hipwear.cycle_split`;
        :class:`hipwear.Simulation` sets it); None (default): every pass is one march.
    split_outcomes : list of (float, bool)
        Each split pass's prediction defect and whether it was accepted.
    """

    def __init__(
        self,
        params: HipParams,
        profile: GaitProfile,
        n_steps: int = 100,
        kinematics: str = "exact",
        *,
        max_cycles: int = 5,
        periodic_tolerance: float = 0.01,
        step_tolerance: float | None = 1e-6,
        load_tolerance: float | None = 1e-4,
        settling_tolerance: float | None = 1e-5,
        warm_start_step: int | None = None,
        max_step_iterations: int | None = 40,
        kernel: Any = None,
        callback: StepCallback | None = None,
        gap: GapFunction | None = None,
        memory_budget_mb: float | None = None,
    ) -> None:
        for name, value, low in (("n_steps", n_steps, MIN_STEPS), ("max_cycles", max_cycles, 2)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise InvalidParameterError(f"{name} = {value!r} must be an integer >= {low}")
        if not (math.isfinite(periodic_tolerance) and 0.0 < periodic_tolerance < 1.0):
            raise InvalidParameterError(
                f"periodic_tolerance = {periodic_tolerance!r} must lie in (0, 1) (relative change)"
            )
        if settling_tolerance is not None and not (
            math.isfinite(settling_tolerance) and 0.0 < settling_tolerance < 1.0
        ):
            raise InvalidParameterError(
                f"settling_tolerance = {settling_tolerance!r} must lie in (0, 1) (a relative residual) "
                "or be None"
            )
        limit_heap_growth()  # long runs: freed factorisations go back to the OS (hipwear._memory)
        self.params = HipParams.from_dict(params.to_dict())
        num = self.params.numerics
        if step_tolerance is not None:
            num.tolerance = step_tolerance
        if load_tolerance is not None:
            num.load_tolerance = load_tolerance
        if max_step_iterations is not None:
            num.max_iterations = max_step_iterations
        self.profile = profile
        self.kinematics = kinematics
        self.n_steps = int(n_steps)
        self.max_cycles = int(max_cycles)
        self.periodic_tolerance = float(periodic_tolerance)
        self.settling_tolerance = settling_tolerance
        self.callback = callback
        self.gap = gap
        self.time_step = profile.period / self.n_steps
        samples = profile.sample(self.n_steps, kinematics)
        self.times: FloatArray = samples["t"]
        self.loads: FloatArray = samples["F"]
        self.omegas: FloatArray = samples["omega"]
        if warm_start_step is None:
            warm_start_step = swing_start(np.linalg.norm(self.loads, axis=1))
        self.warm_start_step = _step_index("warm_start_step", warm_start_step, self.n_steps)
        self.problem = SteadyProblem(
            self.params, self.loads[0], self.omegas[0], kernel=kernel, time_step=self.time_step
        )
        if memory_budget_mb is None:
            memory_budget_mb = MEMORY_BUDGET_MB if self.problem.grid.n <= MEMORY_GRID_LIMIT else 0.0
        self.memory = SolveMemory(memory_budget_mb)
        self.problem.memory = self.memory
        self.floor_m = num.floor_thickness_m if num.floor else None
        # who solves the second half of a warm run's first pass (hipwear.cycle_split); None: unsplit
        self.halves: HalfSolver | None = None
        self._halves_stale = True  # the halves' stored preconditioners predate a memory.clear()
        # split passes so far: (the prediction's state defect, whether it was accepted)
        self.split_outcomes: list[tuple[float, bool]] = []

    @property
    def grid(self) -> CupGrid:
        """The cup grid."""
        return self.problem.grid

    @property
    def split_step(self) -> int:
        """The first step of a split warm pass's second half (:func:`~hipwear.cycle_split.split_position`)."""
        m = split_position(np.linalg.norm(self.loads, axis=1), self.warm_start_step)
        return (self.warm_start_step + m) % self.n_steps

    def _checked_film(self, name: str, film: Any, initial: Any) -> FloatArray | None:
        if film is None:
            return None
        if initial is None:
            raise InvalidParameterError(f"{name} needs initial: the cycle whose state it predicts")
        film = np.asarray(film, dtype=float)
        if film.shape != self.grid.shape or not np.all(np.isfinite(film) & (film > 0)):
            raise InvalidParameterError(
                f"{name} must be a positive finite film of shape {self.grid.shape} (m)"
            )
        return film

    def steady_start(self) -> SteadyResult:
        """Return the steady (no-squeeze) solution at t = 0 (model.md 11 item 4), cold start."""
        prob = self.problem
        prob.set_operating_point(self.loads[0], self.omegas[0], None)
        prob.film_old = None
        prob.memory_key = None
        self._set_gap(float(self.times[0]))
        try:
            return solve_steady(self.params, problem=prob)
        finally:
            prob.set_operating_point(self.loads[0], self.omegas[0], self.time_step)

    def _set_gap(self, t: float) -> None:
        """Put the wear gap at time ``t`` (s) into the problem's extra film (dimensionless)."""
        if self.gap is None:
            return
        gap = np.asarray(self.gap(t), dtype=float)
        if gap.shape != self.grid.shape or not np.all(np.isfinite(gap)):
            raise InvalidParameterError(
                f"the wear gap at t = {t:.4g} s must be a finite array of shape {self.grid.shape} (m)"
            )
        self.problem.extra_film = gap / self.problem.clearance

    def run(
        self,
        initial: tuple[SteadyResult, ...] | None = None,
        reference: CycleRecord | None = None,
        *,
        new_geometry: bool = False,
        start_film: FloatArray | None = None,
        keep_memory: bool = False,
        split_film: FloatArray | None = None,
    ) -> CycleResult:
        """Compute cycles until periodic.

        Parameters
        ----------
        initial : tuple of SteadyResult, optional
            A previous periodic cycle on the same grid and steps (``CycleResult.steps``, e.g.
            before a wear update): its steps are the warm starts of the first cycle, whose step 0
            then follows its last step.  Without it the first cycle starts from the steady
            solution at t = 0, or, on grids above 65 nodes, from the coarse grid's periodic
            cycle (module docstring).
        reference : CycleRecord, optional
            The record of the cycle ``initial`` came from.  The first cycle is then tested for
            periodicity against it, so that after a small geometry update one cycle can suffice
            (model.md 11 item 4: "1-2 warm after an update").  Needs ``initial``.
        new_geometry : bool
            ``initial`` was solved with another geometry (before a wear update): the first cycle
            is then a settling cycle, solved to ``settling_tolerance``.  Needs ``initial``.
        start_film : ndarray (n, n), optional
            The film (m) the first cycle's march starts from: the squeeze term's previous film
            H^{n-1} of its first step and the start its state defect is measured against, in
            place of the film of ``initial``'s step ``warm_start_step - 1``.  A prediction of
            the new geometry's periodic state there (:class:`hipwear.Simulation` extrapolates it
            over the last two updates).  Needs ``initial``.
        keep_memory : bool
            Keep the preconditioners the last run stored (:attr:`memory`) for this run's steps,
            though the geometry (wear gap) changed since: they precondition the same steps after a
            small wear update nearly as well (their rows replaced where a node changed kind,
            :meth:`hipwear.newton.NewtonSolver._preconditioner`).  The results then depend, at
            the level of the Newton tolerance, on the runs before that stored them: a caller that
            must repeat a run exactly repeats the runs since the memory was last cleared
            (:class:`hipwear.Simulation` does on resume).  False (default): nothing stored is
            reused.  The reference merits (the convergence scale of each step) are kept with them:
            those of the run that stored them serve (:class:`~hipwear.ehl.SolveMemory`).
        split_film : ndarray (n, n), optional
            The predicted film (m) of the step before :attr:`split_step`, from which the second
            half of the first cycle's march is solved beside the first (:mod:`hipwear.cycle_split`;
            only with :attr:`halves` set and ``initial`` given).  None there: the film of
            ``initial``'s step ``split_step - 1``.

        Returns
        -------
        CycleResult

        Raises
        ------
        ConvergenceError
            A step did not converge, or the cycle was not periodic after ``max_cycles`` cycles;
            ``.result`` is the :class:`CycleResult` of the cycles computed (None if none was).
        """
        t_start = time.perf_counter()
        n = self.n_steps
        # the geometry (wear gap) may have changed since the last run: nothing stored is reused
        # unless the caller keeps the preconditioners (and repeats their history on resume)
        if not keep_memory:
            self.memory.clear()
            self._halves_stale = True
        if initial is not None and (len(initial) != n or initial[0].grid.n != self.grid.n):
            raise InvalidParameterError(
                f"initial must hold {n} steps on the {self.grid.n}-node grid, got {len(initial)} steps"
            )
        if reference is not None and initial is None:
            raise InvalidParameterError("reference needs initial: the cycle it describes")
        if new_geometry and initial is None:
            raise InvalidParameterError("new_geometry needs initial: the other geometry's cycle")
        start_film = self._checked_film("start_film", start_film, initial)
        split_film = self._checked_film("split_film", split_film, initial)
        guesses: list[SteadyResult] | None = list(initial) if initial is not None else None
        first: SteadyResult | None = None
        begin = 0
        if guesses is None:
            if self.grid.n > SEQUENCE_ABOVE:
                coarse = self._coarse_cycle().steps
                guesses = list(coarse)
                previous = self._interpolated(coarse[-1], len(coarse) - 1)
            else:
                first = previous = self.steady_start()
        else:
            begin = self.warm_start_step
            previous = guesses[begin - 1]
            if start_film is not None:
                film = start_film.copy()
                film.setflags(write=False)
                previous = replace(previous, film=film)
        records: list[CycleRecord] = []
        steps: list[SteadyResult] = []
        for cycle in range(self.max_cycles):
            # the state this cycle starts from (none for a cold cycle whose step 0 is steady)
            start = None if cycle == 0 and first is not None else previous
            num = self.problem.params.numerics
            step_tolerance = num.tolerance
            if cycle == 0 and new_geometry and self.settling_tolerance is not None:
                num.tolerance = max(step_tolerance, self.settling_tolerance)
            # after a cycle that was not periodic: the window of the last n_steps steps is
            # accepted as soon as it reproduces its own start (module docstring: rolling window)
            last_pass = steps if records else None
            accept = None
            if last_pass is not None:

                def accept(k: int, result: SteadyResult, last_pass: list[SteadyResult] = last_pass) -> bool:
                    return state_defect(last_pass[k], result) < self.periodic_tolerance

            try:
                if cycle == 0 and self.halves is not None and initial is not None and guesses is not None:
                    marched, k_end = self._split_pass(previous, guesses, begin, split_film), None
                else:
                    marched, k_end = self._advance(
                        previous, guesses, cycle, first if cycle == 0 else None, begin, accept
                    )
            except ConvergenceError as exc:
                partial = self._result(records, [], False, t_start) if records else None
                raise ConvergenceError(str(exc), partial) from exc
            finally:
                num.tolerance = step_tolerance
            if k_end is not None and last_pass is not None:
                # the window: this pass's steps so far, the last pass's after them
                window = [old if now is None else now for now, old in zip(marched, last_pass, strict=True)]
                record = CycleRecord.from_steps(cycle, self.times, window)
                record = replace(
                    record,
                    change=periodicity_change(records[-1], record, self.floor_m),
                    state_defect=state_defect(last_pass[k_end], window[k_end]),
                )
                records.append(record)
                new_steps = sum(now is not None for now in marched)
                log.info(
                    "cycle %d: the window ending at step %d (%d new steps) reproduces its start "
                    "(state defect %.3g), h_min %.2f-%.2f nm",
                    cycle,
                    k_end,
                    new_steps,
                    record.state_defect,
                    record.h_min_m.min() * 1e9,
                    record.h_min_m.max() * 1e9,
                )
                return self._result(records, window, True, t_start)
            steps = [step for step in marched if step is not None]
            previous = steps[begin - 1]  # the state the next cycle's first step follows
            record = CycleRecord.from_steps(cycle, self.times, steps)
            before = records[-1] if records else reference
            if before is not None:
                record = replace(record, change=periodicity_change(before, record, self.floor_m))
            if start is not None:
                record = replace(record, state_defect=state_defect(start, previous))
            records.append(record)
            guesses = steps
            log.info(
                "cycle %d: h_min %.2f-%.2f nm, h_c %.2f-%.2f nm (mean %.2f), p_max %.2f MPa, "
                "change %.3g, state defect %.3g, %.2f s",
                cycle,
                record.h_min_m.min() * 1e9,
                record.h_min_m.max() * 1e9,
                record.h_central_m.min() * 1e9,
                record.h_central_m.max() * 1e9,
                record.mean_h_central_m() * 1e9,
                record.p_max_pa.max() * 1e-6,
                record.change,
                record.state_defect,
                record.seconds,
            )
            if record.change < self.periodic_tolerance or record.state_defect < self.periodic_tolerance:
                return self._result(records, steps, True, t_start)
        partial = self._result(records, steps, False, t_start)
        raise ConvergenceError(
            f"the gait cycle is not periodic after {self.max_cycles} cycles: the films still change "
            f"by {records[-1].change:.2%} between the last two (tolerance {self.periodic_tolerance:.2%})",
            partial,
        )

    def _coarse_cycle(self) -> CycleResult:
        """Return the periodic cycle on the grid with half the intervals (grid sequencing)."""
        params = HipParams.from_dict(self.params.to_dict())
        params.numerics.grid = self.grid.coarsen().n
        fine_gap = self.gap
        coarse = CycleSolver(
            params,
            self.profile,
            self.n_steps,
            self.kinematics,
            max_cycles=self.max_cycles,
            periodic_tolerance=self.periodic_tolerance,
            step_tolerance=None,
            load_tolerance=None,
            max_step_iterations=None,
            gap=None if fine_gap is None else (lambda t: np.asarray(fine_gap(t))[::2, ::2]),
            memory_budget_mb=COARSE_MEMORY_BUDGET_MB,
        )
        log.info("cold start on %d nodes: first the periodic cycle on %d nodes", self.grid.n, coarse.grid.n)
        return coarse.run()

    def _interpolated(self, coarse: SteadyResult, k: int) -> SteadyResult:
        """Return the coarse-grid state of step ``k`` interpolated onto this grid (unsolved).

        Pressure and eccentricity as :func:`prescribed_state` takes them; the film is the coarse
        film interpolated (not recomputed from the interpolated pressure, whose deformation differs
        by more than the nanometre film): it is the previous film H^{n-1} of the squeeze term of
        the first fine step.
        """
        src, dst = coarse.grid, self.grid
        self.problem.set_operating_point(self.loads[k], self.omegas[k], self.time_step)
        self._set_gap(float(self.times[k]))
        pressure = admissible_pressure(interpolate_field(src, coarse.pressure, dst))
        state = prescribed_state(self.problem, coarse.eccentricity_m, pressure)
        film = interpolate_field(src, coarse.film, dst)
        film.setflags(write=False)
        i, j = dst.nearest_node(self.problem.load)
        return replace(state, film=film, h_min_m=float(film[1:-1, 1:-1].min()), h_central_m=float(film[i, j]))

    def advance_cycle(
        self,
        previous: SteadyResult,
        guesses: list[SteadyResult] | tuple[SteadyResult, ...] | None = None,
        cycle: int = 0,
        first: SteadyResult | None = None,
        start: int = 0,
    ) -> list[SteadyResult]:
        """Compute the steps of one cycle (no periodicity check).

        Parameters
        ----------
        previous : SteadyResult
            State at the step before ``start`` (the end of the previous cycle for ``start=0``,
            t = period - Dt); step ``start`` follows it.
        guesses : sequence of SteadyResult, optional
            Warm starts, one per step (the previous cycle); else each step starts from the last.
        cycle : int
            Cycle number, for messages and the callback.
        first : SteadyResult, optional
            Use this as step 0 instead of solving it (the steady start of the first cycle).
        start : int
            The step the march begins with: the steps are solved in the order start, ...,
            n_steps - 1, 0, ..., start - 1 (one period; :meth:`run`'s warm cycles begin in the
            swing phase).  The callback sees them in that order.

        Returns
        -------
        list of SteadyResult
            The ``n_steps`` converged steps at ``times``, in step order (0 first).
        """
        steps, _ = self._advance(previous, guesses, cycle, first, start)
        return [step for step in steps if step is not None]

    def _advance(
        self,
        previous: SteadyResult,
        guesses: list[SteadyResult] | tuple[SteadyResult, ...] | None,
        cycle: int,
        first: SteadyResult | None,
        start: int,
        accept: Callable[[int, SteadyResult], bool] | None = None,
        count: int | None = None,
    ) -> tuple[list[SteadyResult | None], int | None]:
        """March one cycle as :meth:`advance_cycle` does; stop early after a step that ``accept`` takes.

        Returns the steps in step order (None where the march stopped before them) and the step k
        after which ``accept(k, result)`` returned True (the last one solved), or None.
        ``count``: march only the first ``count`` positions (the first half of a split pass).
        """
        n = self.n_steps
        start = _step_index("start", start, n)
        if first is not None and start != 0:
            raise InvalidParameterError("a given first step (the steady start) needs start = 0")
        steps: list[SteadyResult | None] = [None] * n
        before: SteadyResult | None = None  # the step before ``previous`` in this march
        for position in range(n if count is None else count):
            k = (start + position) % n
            if k == 0 and first is not None:
                result = first
            else:
                guess = fallback = None
                if guesses is not None:
                    guess = guesses[k]
                    if position > 0 and previous is not first:
                        # moved by the change of the step before since the guesses' cycle (the
                        # march's first step follows the guesses' own step before it; a given
                        # first step was not solved from a guess)
                        guess = corrected_guess(guess, guesses[k - 1], previous)
                elif before is not None and before is not first:
                    # no earlier cycle (a cold one): the last two steps extrapolated, the previous
                    # step where Newton fails from there (module docstring, start-up)
                    guess, fallback = corrected_guess(previous, before, previous), previous
                result = self._step(k, cycle, previous, guess, fallback)
            steps[k] = result
            before, previous = previous, result
            accepted = accept is not None and position < n - 1 and accept(k, result)
            if position == n - 1 or accepted:
                trim_heap()  # once per cycle: freed heap pages back to the OS (hipwear._memory)
            if self.callback is not None:
                self.callback(k, cycle, result)
            if accepted:
                return steps, k
        return steps, None

    def _split_pass(
        self,
        previous: SteadyResult,
        guesses: list[SteadyResult],
        begin: int,
        split_film: FloatArray | None,
    ) -> list[SteadyResult | None]:
        """March the first pass of a warm run in two halves (:mod:`hipwear.cycle_split`).

        The second half (from :attr:`split_step`) goes to :attr:`halves` from the predicted
        state before it, while this process marches the first; then the prediction is checked
        against the first half's last film and, where it fails, the second half is solved again
        from that film.  The callback sees the steps in march order, the second half's after
        the first half's.
        """
        halves = self.halves
        assert halves is not None
        n = self.n_steps
        split = self.split_step  # a warm pass begins at warm_start_step: begin
        m = (split - begin) % n
        second = tuple((split + i) % n for i in range(n - m))
        predicted = guesses[split - 1]
        if split_film is not None:
            # no film below the boundary-film floor (the extrapolation can overshoot it)
            film = split_film.copy() if self.floor_m is None else np.maximum(split_film, self.floor_m)
            film.setflags(write=False)
            predicted = replace(predicted, film=film)
        tolerance = self.problem.params.numerics.tolerance
        job = HalfJob(
            steps=second,
            previous=predicted,
            guesses=tuple(guesses[k] for k in second),
            before=None,
            cycle=0,
            tolerance=tolerance,
            clear_memory=self._halves_stale,
        )
        halves.start(job)
        self._halves_stale = False
        with single_thread() if halves.concurrent else nullcontext():
            steps, _ = self._advance(previous, guesses, 0, None, begin, count=m)
            results = halves.finish()
        arrived = steps[split - 1]
        assert arrived is not None
        defect = state_defect(predicted, arrived)  # the start-state rule of the pass itself
        accepted = defect < self.periodic_tolerance
        self.split_outcomes.append((defect, accepted))
        log.info(
            "split pass: the film predicted before step %d is off by %.3g (%s)",
            split,
            defect,
            "accepted" if accepted else "second half solved again",
        )
        if not accepted:
            attempt = tuple(results)
            redo = HalfJob(second, arrived, attempt, predicted, 0, tolerance, False, self.periodic_tolerance)
            halves.start(redo)
            results = halves.finish()
            again = sum(not np.array_equal(a.film, b.film) for a, b in zip(attempt, results, strict=True))
            log.info("split pass: %d of the second half's %d steps solved again", again, len(second))
        for k, result in zip(second, results, strict=True):
            steps[k] = result
            if self.callback is not None:
                self.callback(k, 0, result)
        trim_heap()
        return steps

    def _step(
        self,
        k: int,
        cycle: int,
        previous: SteadyResult,
        guess: SteadyResult | None,
        fallback: SteadyResult | None = None,
    ) -> SteadyResult:
        t_new = self.times[k] if k > 0 else self.profile.period
        try:
            result = self._march(t_new - self.time_step, t_new, previous, guess, 0, key=k, fallback=fallback)
        except ConvergenceError as exc:
            raise ConvergenceError(f"cycle {cycle}, step {k} (t = {self.times[k]:.4g} s): {exc}") from exc
        # the kept steps hold no deformation: nothing reads it, and two cycles of it were 106 MB at
        # 257 nodes (three late updates resumed at 15.4 MC peaked 162,544 KiB lower without it, session 34)
        result = replace(result, deformation=None)
        log.debug(
            "cycle %d step %d t %.4f: h_min %.2f nm, h_c %.2f nm, p_max %.2f MPa, %d iterations",
            cycle,
            k,
            self.times[k],
            result.h_min_m * 1e9,
            result.h_central_m * 1e9,
            result.p_max_pa * 1e-6,
            result.iterations,
        )
        return result

    def _march(
        self,
        t_old: float,
        t_new: float,
        previous: SteadyResult,
        guess: SteadyResult | None,
        depth: int,
        key: int | None = None,
        fallback: SteadyResult | None = None,
    ) -> SteadyResult:
        """Advance from ``previous`` at t_old to t_new (s), halving the step where Newton fails.

        A failed step is retried as two half steps (the load and kinematics interpolated from the
        profile), at most ``_MAX_HALVINGS`` times; the returned result counts the iterations and
        seconds of all its sub-steps.  ``key`` (the step index) selects what the step reuses
        from the previous cycle (:class:`~hipwear.ehl.SolveMemory`); sub-steps reuse nothing.
        ``fallback``: a second start where Newton fails from the first, before the continuation
        (:func:`solve_transient_step`; sub-steps have none).
        """
        load = self.profile.load(t_new)
        omega = self.profile.angular_velocity(t_new, self.kinematics)
        self._set_gap(t_new % self.profile.period)
        self.problem.memory_key = key
        try:
            return solve_transient_step(
                self.problem, previous, load, omega, t_new - t_old, initial=guess, fallback=fallback
            )
        except ConvergenceError:
            if depth >= _MAX_HALVINGS:
                raise
        t_mid = 0.5 * (t_old + t_new)
        log.info("step to t = %.4g s failed; halving it (Dt = %.3g s)", t_new, t_mid - t_old)
        first = self._march(t_old, t_mid, previous, None, depth + 1)
        second = self._march(t_mid, t_new, first, None, depth + 1)
        return replace(
            second,
            iterations=first.iterations + second.iterations,
            work_units=first.work_units + second.work_units,
            seconds=first.seconds + second.seconds,
        )

    def _result(
        self, records: list[CycleRecord], steps: list[SteadyResult], periodic: bool, t_start: float
    ) -> CycleResult:
        seconds = time.perf_counter() - t_start if math.isfinite(t_start) else math.nan
        return CycleResult(
            cycles=tuple(records),
            steps=tuple(steps),
            grid=self.grid,
            periodic=periodic,
            seconds=seconds,
            profile=self.profile.name,
        )
