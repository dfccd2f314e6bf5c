"""The gait cycle's pass in two halves, the second solved beside the first from a predicted state.

A late wear update's cycle is one pass of ``n_steps`` backward-Euler steps, each a Newton solve
warm-started from the same step of the previous update's periodic cycle (:mod:`hipwear.transient`).
The march is sequential only through the film each step hands the next (the squeeze term's
H^{n-1}; nothing else is carried).  So the pass is split where half the cycle's load
lies behind it (:func:`split_position`), and the steps after that are solved, beside the first half,
from a *predicted* film of the step before them, the way the pass itself starts from a predicted
film (:meth:`hipwear.Simulation.warm_start` extrapolates it over the last two updates;
:meth:`hipwear.Simulation.split_film` fits the split's over the last four,
:func:`split_film_weights`).  When
the first half arrives at that step, its film is compared with the prediction by the start-state
rule of the cycle solver (:func:`~hipwear.cycle_records.state_defect` below the periodicity
tolerance, as the pass's own end is compared with its start).  If it passes, the two halves
are the pass; if not, the second half is solved again from the first half's film, warm-started
from its own first attempt, until it rejoins that attempt (:attr:`HalfJob.rejoin`).  Either way
the pass then meets the same periodicity tests as an unsplit one.

Who solves the second half is a :class:`HalfSolver`: :class:`LocalHalves` solves it in this
process after the first (with its own stored preconditioners, :class:`~hipwear.ehl.SolveMemory`),
:class:`hipwear.cycle_worker.ProcessHalves` in a second process on the other core while this one
solves the first.  Both give the same results bit for bit (the worker's steps are the same
arithmetic on the same inputs, its memory sees the same sequence of solves), so the choice of
where it runs never changes a result.

Measured (Head 28, 65 nodes, late updates): a step is one Newton iteration, ~2 ms, about
uniform over the cycle, so the middle position splits the work in two; the pass's own state
defects are 4e-4 to 3e-3 against the 1 % tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .cycle_records import state_defect
from .ehl import SolveMemory, SteadyResult
from .grid import FloatArray
from .time_step import corrected_guess

if TYPE_CHECKING:
    from .transient import CycleSolver

__all__ = ["SPLIT_FIT_FILMS", "HalfJob", "HalfSolver", "LocalHalves", "split_film_weights", "split_position"]


@dataclass(frozen=True)
class HalfJob:
    """A run of consecutive time steps of one pass, solved from a given state (module docstring).

    Attributes
    ----------
    steps : tuple of int
        The step indices in march order (consecutive modulo ``n_steps``).
    previous : SteadyResult
        The state before the first of them: its film is the first step's H^{n-1}.
    guesses : tuple of SteadyResult
        One warm start per step, the same steps of an earlier solution.
    before : SteadyResult or None
        The state ``guesses[0]`` followed, if its guess is to be moved by ``previous - before``
        (:func:`~hipwear.time_step.corrected_guess`); None: the first guess as it is.  Every
        later guess is moved by the change of the step before it, as in the serial march.
    cycle : int
        The pass's cycle index (messages).
    tolerance : float
        The Newton tolerance of these steps (the pass's: a settling pass is solved looser).
    clear_memory : bool
        Forget the stored preconditioners first (a new run that keeps none).
    rejoin : float or None
        For a second half solved again (its guesses the first attempt): stop at the first step
        whose film is within this of the attempt's (:func:`~hipwear.cycle_records.state_defect`)
        and keep the attempt's later steps, as the cycle solver's rolling window accepts a pass
        at the first step that reproduces the last pass's (:mod:`hipwear.transient`).  None:
        every step.  Measured (Head 28, 129 nodes, late updates, split at step 27): a first
        half's film 7.6 % off the prediction; the steps solved again differ from the attempt's by
        3.7, 2.8, 2.0, 1.4, 1.1 and 0.80 %, so six of its 35 steps are solved again (session 39).
    """

    steps: tuple[int, ...]
    previous: SteadyResult
    guesses: tuple[SteadyResult, ...]
    before: SteadyResult | None
    cycle: int
    tolerance: float
    clear_memory: bool
    rejoin: float | None = None

    def solve(self, solver: CycleSolver) -> list[SteadyResult]:
        """March the steps on ``solver`` (its problem's memory is the one these steps use)."""
        num = solver.problem.params.numerics
        saved = num.tolerance
        num.tolerance = self.tolerance
        try:
            previous = self.previous
            results: list[SteadyResult] = []
            for i, k in enumerate(self.steps):
                guess = self.guesses[i]
                followed = self.before if i == 0 else self.guesses[i - 1]
                if followed is not None:
                    guess = corrected_guess(guess, followed, previous)
                previous = solver._step(k, self.cycle, previous, guess)
                results.append(previous)
                rejoined = self.rejoin is not None and state_defect(self.guesses[i], previous) < self.rejoin
                if rejoined and i + 1 < len(self.steps):
                    results.extend(self.guesses[i + 1 :])
                    break
            return results
        finally:
            num.tolerance = saved


class HalfSolver(Protocol):
    """Solves a :class:`HalfJob` somewhere while the caller marches the other half.

    ``concurrent``: whether the job runs beside the caller (then the caller's own work keeps to
    one thread, :func:`hipwear._parallel.single_thread`).
    """

    concurrent: bool

    def start(self, job: HalfJob) -> None:
        """Begin ``job`` (a :class:`LocalHalves` only records it)."""

    def finish(self) -> list[SteadyResult]:
        """Return the results of the job begun last, in its march order (raises its ConvergenceError)."""
        ...


class LocalHalves:
    """The second half solved in this process, after the first, with its own stored preconditioners.

    ``memory_budget_mb``: the bound of that :class:`~hipwear.ehl.SolveMemory` (the solver's own
    budget: a second process would keep as much for its steps).
    """

    def __init__(self, solver: CycleSolver, memory_budget_mb: float) -> None:
        self.solver = solver
        self.memory = SolveMemory(memory_budget_mb)
        self.concurrent = False
        self._job: HalfJob | None = None

    def start(self, job: HalfJob) -> None:
        """Record ``job``; :meth:`finish` solves it."""
        self._job = job

    def finish(self) -> list[SteadyResult]:
        """Solve the recorded job with this object's memory in place of the solver's."""
        job, self._job = self._job, None
        if job is None:
            raise RuntimeError("LocalHalves.finish() without a job started")
        if job.clear_memory:
            self.memory.clear()
        problem = self.solver.problem
        own = problem.memory
        problem.memory = self.memory
        try:
            return job.solve(self.solver)
        finally:
            problem.memory = own


# the second half begins at the step (in march order) at which the load summed from the pass's
# start reaches this share of the cycle's (module docstring)
SPLIT_LOAD_SHARE = 0.5


def split_position(load_magnitude: Any, start: int) -> int:
    """Return the march position at which a pass begun at step ``start`` is split in two.

    The position of the step at which the load summed over the steps from ``start`` (that step
    included) first reaches ``SPLIT_LOAD_SHARE`` (half) of the cycle's sum, between 1 and
    ``n_steps - 1``: the halves carry the same load, and a step's cost grows with its load (the
    contact, its dense window, the Newton work).  It depends only on the gait profile, so a
    resumed run splits where the uninterrupted one did.  ProSim from step 62: step 27, on the
    falling side of the first load peak (the second half is steps 27-61, 35 steps).

    Where the prediction before it fails (the film the first half arrives at differs from the
    predicted one by more than the periodicity tolerance), the second half is solved again only
    until it rejoins its first attempt (:attr:`HalfJob.rejoin`), a few steps; so the split may lie
    where the film is predicted poorly.  Measured (Head 28, full fresh 15 MC runs, the worker
    process, session 39, two pairs one after the other on a machine whose speed drifted): 129
    nodes 441.3 and 457.4 s against 592.7 and 441.1 s from step 7 (the previous rule: the first
    step above 2/3 of the peak load, where the film is predicted within the tolerance at nearly
    every late update), late updates' medians 2.25 and 2.13 s against 2.82 and 2.28 s; 119 and 11
    of 149 splits failed, 494 and 279 steps solved again; V = 0.1925229 and 0.1925216 mm^3; 65
    nodes about even (108.8 against 113.6 s, two pairs).  Before the rejoin, every failed split
    solved its whole second half again, and later splits gained nothing over a full run
    (session 36: docs/performance-log.md).
    """
    load = np.asarray(load_magnitude, dtype=float)
    n = load.size
    order = (start + np.arange(n)) % n
    total = float(load.sum())
    if not total > 0.0 or load.max() == load.min():
        return min(max(n // 2, 1), n - 1)  # constant (or no) load: the middle
    position = int(np.searchsorted(np.cumsum(load[order]), SPLIT_LOAD_SHARE * total))
    return min(max(position, 1), n - 1)


# the predicted film before the second half is fitted over this many updates' films (from then on)
SPLIT_FIT_FILMS = 4


def split_film_weights(solved_at: Any, target: float) -> FloatArray:
    """Return the weights of the split film's prediction from the films of the last four updates.

    The least-squares quadratic in the cycles worn through the four films of the step before the
    split (those of the last four updates' periodic cycles, oldest first, solved with the wear
    of ``solved_at`` cycles), evaluated at ``target`` (the cycles worn at the next update): the
    prediction is ``sum_j w_j F_j`` node by node.  Equal intervals give w = (0.75, -1.25, -0.75,
    2.25).  The linear extrapolation of the last two, F_u + r (F_u - F_{u-1}), is off by the
    second difference of the films, which the running-in makes large early in a run; a
    quadratic through the last three (weights 1, -3, 3) removes that but amplifies the films'
    update-to-update noise (their Newton tolerance) late in a run; the fit over four does both.

    Measured (Head 28, 65 nodes, 15 MC, the films of step 6 of each update's periodic cycle,
    session 35): predictions off by 1 % or more (a failed split, the second half solved again)
    at 12 of the 145 updates from the sixth on against 27 for the linear extrapolation (62 for the
    quadratic through three), at 2 against 15 of the 120 from the 31st on (median defect 0.28 %
    against 0.51 %).  In a full run: 15 second halves solved again against 31, the same
    27 updates in two passes, V = 0.209137 against 0.209163 mm^3 (one unsplit march: 0.209137).
    """
    t = np.asarray(solved_at, dtype=float)
    if t.shape != (SPLIT_FIT_FILMS,) or not np.all(np.diff(t) > 0.0) or not target > t[-1]:
        raise ValueError(
            f"solved_at must be {SPLIT_FIT_FILMS} increasing cycle counts below target, got {t}, {target}"
        )
    scale = t[-1] - t[-2]
    tau = (t - t[-1]) / scale
    at = (target - t[-1]) / scale
    basis = np.vander(tau, 3, increasing=True)  # 1, tau, tau^2
    weights: FloatArray = np.array([1.0, at, at * at]) @ np.linalg.solve(basis.T @ basis, basis.T)
    return weights
