"""Wear over millions of gait cycles: the driver behind ``hipwear run`` and the dashboard (model.md 7.2, 11).

One geometry update (model.md 7.2, W2-W4; 11 item 4):

1. the gait cycle is solved with the current worn geometry (the film sees
   ``d_c + d_h(Q(t)^T r_hat)``, model.md section 2) until periodic: warm-started from the previous
   update's periodic cycle (each step's guess moved by the change of the step before it,
   :func:`hipwear.time_step.corrected_guess`), whose record is also the reference of the first
   periodicity test, so one cycle suffices when the update changed little; cycles are added until h_min(t)
   (:mod:`hipwear.transient`) *and* the cup wear per cycle change by less than
   ``periodic_tolerance`` between consecutive cycles, or until a cycle ends within that
   tolerance of the film it started from (it then repeats itself, :mod:`hipwear.transient`);
   after a cycle that does not, the march goes on only until the last period's steps pass that
   test (the cycle solver's rolling window), and the wear is that window's, step by step.
   The films of that cycle are the start (H^{n-1}) of the new one: the head follows the slowly
   growing wear, so the film changes little.  (Measured on 33 nodes: the first cycle after an
   early update still differs from the second by ~10 % step-wise, the second from the third by
   < 0.1 %; with the start-state rule early updates take 2 cycles, 3 before it.  Carrying the
   films over with the new wear gap added, or re-seating the head guess by it, made that worse
   and was dropped.)  From the third update on, the warm starts and the film the march starts
   from are the last two updates' periodic cycles extrapolated linearly in the cycles worn
   (:meth:`Simulation.warm_start`): off by the second difference where the old cycle is off by
   the first, so that once the wear slows the first cycle reproduces its own start and is
   accepted alone (Head 28, 65 nodes, 15 MC: 123 of 150 updates in one cycle against 19
   without, 177 cycles against 281, 566.8 s against 792.7 s; the cup volume 1.5e-4 lower,
   inside what the 1 % periodicity tolerance allows: see the README);
   the first of these cycles settles the start-up transient of the changed gap and is solved to
   the looser ``CycleSolver.settling_tolerance`` (1e-5);
2. the wear of that periodic cycle is accumulated per time step on the cup grid and, through
   Q(t_k), on the head grid (:class:`hipwear.wear.CycleWearAccumulator`);
3. the geometry is updated with DN times the cycle maps (DN = ``WearLaw.update_interval``; the
   last update takes the cycles left; with ``WearLaw.max_deposit`` set, fewer cycles where DN
   would deposit more than that depth), and an immutable :class:`Snapshot` is recorded.  With
   ``WearLaw.update_scheme = "implicit"`` (the default) the maps are first corrected for the
   pressure change the deposit itself causes (:mod:`hipwear.wear_update`, linearised backward
   Euler); with ``"explicit"`` they are the periodic cycle's own (model.md W4).

The time steps' preconditioners (:class:`hipwear.ehl.SolveMemory`, grids up to 129 nodes) are
kept from one update to the next after an update solved in one cycle, for up to
``RunSettings.preconditioner_lineage`` updates (a *lineage*; 8 by default), their rows replaced
where a node changed kind since their build; the first update of a lineage builds them afresh.
Head 28, 65 nodes, late in a 15 MC run (session 27): an update builds 2-20 of its 100
preconditioners instead of 94-99.  An update's results depend on the preconditioners the
lineage's earlier updates built, at the level of the Newton tolerance, so results files store
the state the lineage started from (:meth:`Simulation.resume_state`) rather than the latest,
and a resumed run repeats the updates since (:func:`hipwear.results.load_simulation`): it then
equals an uninterrupted run (issue 4, acceptance 5).

Split passes (``RunSettings.split_cycle``, :mod:`hipwear.cycle_split`): from the second update on,
the first pass of an update is marched in two halves at once, the second (ProSim: steps 27-61)
from the film before it predicted by the same extrapolation as the pass's start, and from the
fifth update on by a least-squares quadratic through the last four updates' films there
(:meth:`Simulation.split_film`); where the first half's film there differs from the prediction
by more than the periodicity tolerance, the second half is solved again from it until it
rejoins its first attempt (:class:`hipwear.cycle_split.HalfJob`).  Up to 257
nodes (``SPLIT_AUTO_GRID_LIMIT``; 129 before session 37) the second half runs in a worker process
on the other core (:mod:`hipwear.cycle_worker`; :meth:`Simulation.close` ends it); the results do
not depend on where it runs.  Above 129 nodes the snapshots' maps are kept in a temporary file
(:meth:`Simulation.kept`, :mod:`hipwear.map_spill`), which makes room for the worker there.

With the explicit scheme the wear of the update from N to N + DN is thus the wear of the
periodic cycle at the geometry of N; ``Snapshot.cycle_wear`` is that cycle's wear either way.
A failure (a step that does not converge, a cycle that does not become periodic, a non-finite
value) raises :class:`hipwear.errors.SimulationError` whose ``.result`` is the list
of snapshots completed; the simulation itself is left at the last good update.

Example (a short, coarse run; the paper's run is ``RunSettings(cycles=15_000_000)`` at grid >= 65)::

    from hipwear import Simulation, get_preset
    from hipwear.wear_params import RunSettings, WearLaw

    params = get_preset("head28"); params.numerics.grid = 33
    sim = Simulation(params, WearLaw(update_interval=250_000), RunSettings(cycles=1_000_000, steps=20))
    for snap in sim.snapshots():
        print(snap.cycles, snap.volume_cup_m3 * 1e9, "mm^3")
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .cycle_records import CycleRecord, CycleResult
from .cycle_split import SPLIT_FIT_FILMS, split_film_weights
from .cycle_worker import WearGap, half_solver
from .ehl import MEMORY_GRID_LIMIT, SteadyResult, admissible_pressure
from .errors import ConvergenceError, InvalidParameterError, SimulationError
from .gait import GaitProfile, load_profile
from .grid import CupGrid, FloatArray, set_frozen
from .map_spill import MapSpill
from .params import HipParams
from .transient import CycleSolver
from .wear import CycleWearAccumulator, HeadGrid, WearState, contact_mobility, sliding_speed
from .wear_params import RunSettings, WearLaw
from .wear_sampling import SAMPLING_BUDGET_MB, SamplingPlans
from .wear_update import implicit_cycle_wear

__all__ = ["CycleWear", "LineageStart", "PriorCycle", "RestartState", "Simulation", "Snapshot"]

StepCallback = Callable[[int, int, SteadyResult], None]

log = logging.getLogger(__name__)

M3_TO_MM3 = 1e9
PER_MC = 1e6
# ``RunSettings.split_cycle = "auto"`` splits the passes up to this many nodes (the two processes'
# memory at 257 nodes: see RunSettings.split_cycle)
SPLIT_AUTO_GRID_LIMIT = 257


@dataclass(frozen=True)
class CycleWear:
    """Wear of one periodic gait cycle (model.md W3), SI units.

    Attributes
    ----------
    cup : ndarray, shape (n, n)
        Cup wear depth per cycle (m).
    head : ndarray, shape (n_h, 2(n_h - 1))
        Head wear depth per cycle (m).
    volume_cup_m3, volume_head_m3 : float
        Worn volume per cycle, sum d A (m^3).
    """

    cup: FloatArray = field(repr=False)
    head: FloatArray = field(repr=False)
    volume_cup_m3: float
    volume_head_m3: float

    def __post_init__(self) -> None:
        set_frozen(self, cup=self.cup, head=self.head)


@dataclass(frozen=True)
class Snapshot:
    """State after one geometry update (immutable; arrays read-only), SI units.

    In :attr:`Simulation.history` above 129 nodes its maps (and those of its ``cycle`` and
    ``cycle_wear``) are read-only :class:`numpy.memmap` arrays of a temporary file
    (:meth:`Simulation.kept`): ndarrays with the same values.

    Attributes
    ----------
    index : int
        Update number, 1 for the first.
    cycles : int
        Gait cycles accounted for after this update, N.
    interval : int
        Cycles this update added (DN, or fewer for the last one).
    volume_cup_m3, volume_head_m3 : float
        Accumulated worn volumes (m^3).
    max_depth_cup_m, max_depth_head_m : float
        Maximum accumulated wear depths (m).
    wear_depth_cup : ndarray, shape (n, n)
        Accumulated cup wear depth d_c on the cup grid (m).
    wear_depth_head : ndarray, shape (n_h, 2(n_h - 1))
        Accumulated head wear depth d_h on the head grid (m).
    cycle : CycleRecord
        Diagnostics of the periodic cycle whose wear this update added, i.e. the films and
        pressures at the geometry of the previous snapshot (unworn for the first).
    cycle_wear : CycleWear
        That cycle's wear maps and volumes (model.md W3; with the implicit update the geometry
        received the corrected maps, see :mod:`hipwear.wear_update`).
    cycles_solved : int
        Gait cycles solved for this update until periodic (passes of the march: one that the
        rolling window ended early counts as one).
    seconds : float
        Wall time of the whole simulation so far (s), earlier sessions of a resumed run included.
    """

    index: int
    cycles: int
    interval: int
    volume_cup_m3: float
    volume_head_m3: float
    max_depth_cup_m: float
    max_depth_head_m: float
    wear_depth_cup: FloatArray = field(repr=False)
    wear_depth_head: FloatArray = field(repr=False)
    cycle: CycleRecord = field(repr=False)
    cycle_wear: CycleWear = field(repr=False)
    cycles_solved: int
    seconds: float

    def __post_init__(self) -> None:
        set_frozen(self, wear_depth_cup=self.wear_depth_cup, wear_depth_head=self.wear_depth_head)

    @property
    def wear_rate_mm3_per_MC(self) -> float:  # noqa: N802 (unit in the name)
        """Current cup wear rate: the last periodic cycle's volume per cycle, in mm^3 per 1e6 cycles."""
        return self.cycle_wear.volume_cup_m3 * M3_TO_MM3 * PER_MC


@dataclass
class RestartState:
    """What the next update needs besides the wear maps: the last periodic cycle (SI units).

    Stored in results files so that a resumed run repeats the uninterrupted one exactly.

    Attributes
    ----------
    steps : tuple of SteadyResult
        The last periodic cycle's steps (warm starts of the next update's first cycle).
    record : CycleRecord
        Its record (the reference of the next periodicity test).
    cycle_volume_m3 : float
        Its cup wear per cycle, as measured for the wear periodicity test (m^3).
    prior : PriorCycle or None
        What the extrapolated warm start of the next update needs of the periodic cycle of the
        update before (:meth:`Simulation.warm_start`); None when there was none (the first update).
    """

    steps: tuple[SteadyResult, ...]
    record: CycleRecord
    cycle_volume_m3: float
    prior: PriorCycle | None = field(default=None, repr=False)


@dataclass(frozen=True)
class PriorCycle:
    """The periodic cycle of the update before the restart cycle's, as far as warm starts read it (SI).

    Attributes
    ----------
    pressure : ndarray, shape (n_steps, n, n)
        Pressure of each step (Pa).
    eccentricity_m : ndarray, shape (n_steps, 3)
        Eccentricity of each step (m).
    start_film : ndarray, shape (n, n)
        Film (m) of the step the march starts from (``CycleSolver.warm_start_step - 1``).
    split_film : ndarray, shape (n, n), or None
        Film (m) of the step before the second half of a split pass (``CycleSolver.split_step -
        1``, :mod:`hipwear.cycle_split`); None in files written before it was kept.
    earlier_split_films : tuple of ndarray (n, n)
        The same film of the (up to ``SPLIT_FIT_FILMS - 2``) updates before this one's, oldest
        first (:meth:`Simulation.split_film` fits the last four); empty in files written before
        session 35.
    split_step : int or None
        The step whose film ``split_film`` and ``earlier_split_films`` are (a split elsewhere does
        not use them, :meth:`Simulation.split_film`); None without a split film.
    """

    pressure: FloatArray = field(repr=False)
    eccentricity_m: FloatArray
    start_film: FloatArray = field(repr=False)
    split_film: FloatArray | None = field(default=None, repr=False)
    earlier_split_films: tuple[FloatArray, ...] = field(default=(), repr=False)
    split_step: int | None = None

    @classmethod
    def of(
        cls,
        steps: tuple[SteadyResult, ...],
        start_step: int,
        split_step: int,
        before: PriorCycle | None = None,
    ) -> PriorCycle:
        """Return the part of the periodic cycle ``steps`` that :meth:`Simulation.warm_start` reads.

        ``before``: the prior cycle of ``steps``' own update, whose split films are carried on
        (``earlier_split_films``).
        """
        earlier: tuple[FloatArray, ...] = ()
        if before is not None and before.split_film is not None and before.split_step == split_step:
            earlier = (*before.earlier_split_films, before.split_film)[-(SPLIT_FIT_FILMS - 2) :]
        return cls(
            pressure=np.stack([np.asarray(s.pressure) for s in steps]),
            eccentricity_m=np.stack([np.asarray(s.eccentricity_m, dtype=float) for s in steps]),
            start_film=np.array(steps[start_step].film, dtype=float),
            split_film=np.array(steps[split_step].film, dtype=float),
            earlier_split_films=earlier,
            split_step=split_step,
        )


@dataclass(frozen=True)
class LineageStart:
    """The state a preconditioner lineage started from: what a resumed run repeats the lineage from.

    Attributes
    ----------
    updates : int
        Geometry updates done at that state.
    restart : RestartState or None
        The restart state then (None before the first update).
    cup_depth, head_depth : ndarray
        The accumulated wear depths then (m), exactly.
    """

    updates: int
    restart: RestartState | None = field(repr=False)
    cup_depth: FloatArray = field(repr=False)
    head_depth: FloatArray = field(repr=False)


def _map_spill() -> MapSpill | None:
    """Return the temporary file of the history's maps, or None (kept in memory) if none can be made."""
    try:
        return MapSpill()
    except OSError as exc:
        log.warning("no temporary file for the history's maps (%s): they are kept in memory", exc)
        return None


def _copy_law(wear: WearLaw | None) -> WearLaw:
    return WearLaw() if wear is None else WearLaw.from_dict(wear.to_dict())


def _copy_settings(settings: RunSettings | None) -> RunSettings:
    return RunSettings() if settings is None else RunSettings.from_dict(settings.to_dict())


class Simulation:
    """Wear of cup and head over ``settings.cycles`` gait cycles (module docstring).

    Parameters
    ----------
    params : HipParams
        Bearing, lubricant and numerics (grid, kernel, floor); copied.
    wear : WearLaw, optional
        Wear law and update interval; defaults of model.md 7.1-7.3 when omitted; copied.
    settings : RunSettings, optional
        Total cycles, gait, steps per cycle, kinematics, periodicity; copied.
    profile : GaitProfile, optional
        The gait profile itself (overrides ``settings.gait``, which then only names it).
    kernel : object, optional
        Prebuilt elastic kernel for the grid (reused across simulations).
    step_callback : callable, optional
        ``step_callback(step_index, cycle_index, result)`` after every converged time step (UI
        streaming of the film while a cycle runs), in march order: the cycles after the first
        update begin in the swing phase (``CycleSolver.warm_start_step``, ProSim step 62), so
        ``step_index`` runs 62, ..., 99, 0, ..., 61 there.

    Raises
    ------
    InvalidParameterError
        Inconsistent settings (fewer cycles than one update interval), an unknown gait, or a
        floor of the wear law different from the solver's.
    """

    def __init__(
        self,
        params: HipParams,
        wear: WearLaw | None = None,
        settings: RunSettings | None = None,
        *,
        profile: GaitProfile | None = None,
        kernel: Any = None,
        step_callback: StepCallback | None = None,
    ) -> None:
        self.params = HipParams.from_dict(params.to_dict())
        self.wear = _copy_law(wear)
        self.settings = _copy_settings(settings)
        total, interval = self.settings.cycles, self.wear.update_interval
        if total < interval:
            raise InvalidParameterError(
                f"cycles = {total:g} is smaller than the update interval {interval:g} cycles: "
                "the run must contain at least one geometry update (lower update_interval or raise cycles)"
            )
        self.profile = load_profile(self.settings.gait) if profile is None else profile
        self.step_callback = step_callback
        self.solver = CycleSolver(
            self.params,
            self.profile,
            self.settings.steps,
            self.settings.kinematics,
            max_cycles=self.settings.max_cycles_per_update,
            periodic_tolerance=self.settings.periodic_tolerance,
            kernel=kernel,
            callback=self._on_step,
        )
        grid = self.solver.grid
        self.head_grid = HeadGrid.matching(grid)
        self.state = WearState(grid, self.head_grid)
        # the map transfers' cells and weights per step rotation (hipwear.wear_sampling), kept up
        # to 129 nodes (133 MB there; none at 257, whose memory goal is 2 GB)
        budget = SAMPLING_BUDGET_MB if grid.n <= MEMORY_GRID_LIMIT else 0.0
        self._plans = SamplingPlans(grid, self.head_grid, budget)
        self._wear_gap = WearGap(self.state, self.profile, self._plans)
        self.solver.gap = self._wear_gap
        split = self.settings.split_cycle
        if split == "on" or (split == "auto" and grid.n <= SPLIT_AUTO_GRID_LIMIT):
            self.solver.halves = half_solver(self.solver, self._depths, budget)
        samples = self.profile.sample(self.settings.steps, self.settings.kinematics)
        self._rotations: FloatArray = samples["Q"]
        self._omegas: FloatArray = samples["omega"]
        # the sliding speed of each step, kept up to MEMORY_GRID_LIMIT nodes (above, 100 maps are
        # 53 MB, and one takes about 0.5 ms to compute at 257 nodes against a step's 250 ms)
        self._speeds: FloatArray | None = (
            np.stack([sliding_speed(grid, w) for w in self._omegas]) if grid.n <= MEMORY_GRID_LIMIT else None
        )
        self.history: list[Snapshot] = []
        # above 129 nodes the snapshots' maps live in a temporary file (hipwear.map_spill: 0.63 GB
        # after 150 updates at 257 nodes; each results write reads the new update's, a full one all)
        self._spill = _map_spill() if grid.n > MEMORY_GRID_LIMIT else None
        self.restart: RestartState | None = None
        self.seconds_before = 0.0  # wall time of earlier sessions (resumed runs)
        # the state the current preconditioner lineage started from, and its updates so far
        # (0: the next update starts a lineage; module docstring)
        self.lineage: LineageStart | None = None
        self._lineage_updates = 0
        # the snapshots of the results file this simulation was loaded from: its next updates
        # repeat those after its restart state (hipwear.results.load_simulation)
        self.file_history: list[Snapshot] = []
        self._cycle_volume = math.nan
        self._run_volumes: list[float] = []  # cup wear per cycle (m^3) of each complete pass of a solver run
        self._run_rates: list[FloatArray] = []  # wear rate per step (step order), the latest pass's
        # the wear mobility of each step with the step it is of (the implicit update reuses it)
        self._run_mobilities: dict[int, tuple[SteadyResult, FloatArray]] = {}
        self._step_volumes = np.zeros(0)  # cup wear of each step (m^3 per cycle), the latest pass's
        self._run_cycle = -1  # the cycle index of the solver run whose steps are arriving

    # ------------------------------------------------------------------ properties
    @property
    def grid(self) -> CupGrid:
        """The cup grid."""
        return self.solver.grid

    @property
    def cycles(self) -> int:
        """Gait cycles accounted for so far, N."""
        return int(self.state.cycles)

    @property
    def finished(self) -> bool:
        """Whether ``settings.cycles`` cycles have been accounted for."""
        return self.cycles >= self.settings.cycles

    @property
    def time_step(self) -> float:
        """Time step Dt (s)."""
        return float(self.solver.time_step)

    # ------------------------------------------------------------------ hooks into the cycle solver
    def _depths(self) -> tuple[FloatArray, FloatArray] | None:
        """Return the wear depths (cup, head; m) the gap is sampled from, None before any wear."""
        return (self.state.cup_depth, self.state.head_depth) if self._wear_gap.worn else None

    def _speed(self, k: int) -> FloatArray:
        """Sliding speed v (m/s) at the cup nodes at step ``k`` (model.md 3.1)."""
        if self._speeds is not None:
            return self._speeds[k]
        return sliding_speed(self.grid, self._omegas[k])

    def _on_step(self, k: int, cycle: int, result: SteadyResult) -> None:
        # the steps of a cycle arrive in march order (a warm cycle begins in the swing phase); a
        # pass that ends early (the cycle solver's rolling window) leaves the last pass's later
        # steps in place: the rates and volumes per step are those of the window either way
        mobility = contact_mobility(result.pressure, result.film, self._speed(k), self.wear)
        rate = result.pressure * mobility  # wear_rate's product
        if self._speeds is not None:  # kept up to MEMORY_GRID_LIMIT nodes, as the speeds
            self._run_mobilities[k] = (result, mobility)
        if cycle != self._run_cycle:
            if self._run_cycle >= 0:
                self._run_volumes.append(float(np.sum(self._step_volumes)))  # the pass before, complete
            self._run_cycle = cycle
        self._run_rates[k] = rate
        self._step_volumes[k] = float(np.sum(rate * self.grid.node_area)) * self.time_step
        if self.step_callback is not None:
            self.step_callback(k, cycle, result)

    # ------------------------------------------------------------------ one update
    def run_cycle(self, keep_preconditioners: bool = False) -> tuple[CycleResult, CycleWear, int]:
        """Solve the gait cycle at the current geometry until periodic; return it and its wear.

        ``keep_preconditioners``: start from the time steps' preconditioners the last cycle
        stored (:meth:`step` decides: the preconditioner lineage of the module docstring); by
        default nothing stored is reused.

        Returns
        -------
        result : CycleResult
            The last call of the cycle solver (its last cycle is the periodic one).
        wear : CycleWear
            Wear of the periodic cycle (model.md W2-W3).
        solved : int
            Gait cycles solved.

        Raises
        ------
        SimulationError
            A step did not converge or the cycle is not periodic within
            ``settings.max_cycles_per_update`` cycles.
        """
        tol = self.settings.periodic_tolerance
        limit = self.settings.max_cycles_per_update
        restart = self.restart
        initial, start_film = self.warm_start()
        split_film = self.split_film()
        reference = None if restart is None else restart.record
        ref_volume = None if restart is None else restart.cycle_volume_m3
        solved = 0
        new_geometry = initial is not None  # the restart cycle was solved before the last update
        while True:
            self._run_volumes = []
            self._run_cycle = -1
            self._run_rates = [np.zeros(0)] * self.settings.steps
            self._run_mobilities = {}
            self._step_volumes = np.zeros(self.settings.steps)
            self.solver.max_cycles = max(2, limit - solved) if initial is None else max(1, limit - solved)
            try:
                result = self.solver.run(
                    initial=initial,
                    reference=reference,
                    new_geometry=new_geometry,
                    start_film=start_film,
                    keep_memory=keep_preconditioners,
                    split_film=split_film,
                )
            except ConvergenceError as exc:
                raise SimulationError(
                    f"update {len(self.history) + 1} (N = {self.cycles:g} cycles): {exc}", list(self.history)
                ) from exc
            solved += len(result.cycles)
            volumes = [*self._run_volumes, float(np.sum(self._step_volumes))]  # the last: the accepted cycle
            before = volumes[-2] if len(volumes) >= 2 else ref_volume
            change = math.inf if not before else abs(volumes[-1] - before) / abs(before)
            # a cycle that reproduces its own start state is periodic: the next one repeats it
            if change < tol or result.last.state_defect < tol:
                break
            if solved >= limit:
                raise SimulationError(
                    f"update {len(self.history) + 1} (N = {self.cycles:g} cycles): the wear per cycle still "
                    f"changes by {change:.2%} after {solved} cycles (tolerance {tol:.2%})",
                    list(self.history),
                )
            initial, reference, ref_volume = result.steps, result.last, volumes[-1]
            new_geometry = False
            start_film = split_film = None
        wear = self._cycle_wear(self._run_rates)
        self._cycle_volume = volumes[-1]
        return result, wear, solved

    def warm_start(self) -> tuple[tuple[SteadyResult, ...] | None, FloatArray | None]:
        """Return the next update's warm-start cycle and the film its march starts from (m).

        From the third update on, the periodic cycles of the last two updates, X_u (the restart
        cycle) and X_{u-1} (:class:`PriorCycle`), are extrapolated linearly in the cycles worn,
        ``X_u + r (X_u - X_{u-1})`` with r the ratio of the last two update intervals: each
        step's pressure (clipped to p >= 0, and 0 where it is 0 in X_u) and eccentricity, and
        the film of the step the march starts from (clipped to [F_u / 2, 2 F_u]).  The geometry
        changes smoothly from update to update, so the extrapolated cycle is off by the second
        difference of the solutions where the old one is off by the first.  Only warm starts
        and the start state change; every step is solved as before and the periodicity tests
        are the same.  Before, or where a film is not positive: the restart cycle itself and no
        start film (None, None before the first update).
        """
        restart = self.restart
        if restart is None:
            return None, None
        prior = restart.prior
        film = self._extrapolated_film(
            self.solver.warm_start_step - 1, None if prior is None else prior.start_film
        )
        if prior is None or film is None:
            return restart.steps, None
        r = self._interval_ratio()
        steps = []
        for k, step in enumerate(restart.steps):
            p_now = np.asarray(step.pressure)
            pressure = np.where(p_now > 0.0, p_now + r * (p_now - prior.pressure[k]), 0.0)
            e_now = np.asarray(step.eccentricity_m)
            ecc = e_now + r * (e_now - prior.eccentricity_m[k])
            steps.append(replace(step, pressure=admissible_pressure(pressure), eccentricity_m=ecc))
        return tuple(steps), film

    def _interval_ratio(self) -> float:
        """r: the last update interval over the one before (the extrapolation's step)."""
        return self.history[-1].interval / self.history[-2].interval

    def _extrapolated_film(
        self, k: int, before: FloatArray | None, earlier: tuple[FloatArray, ...] = ()
    ) -> FloatArray | None:
        """Return the restart cycle's film of step ``k`` extrapolated from ``before`` (the prior's).

        ``F_u + r (F_u - F_{u-1})``, or, with the films of the two updates before the prior's
        (``earlier``, oldest first), the least-squares quadratic in the cycles worn through all
        four (:func:`~hipwear.cycle_split.split_film_weights`); clipped to [F_u / 2, 2 F_u].  None
        before the third update, without ``before`` or where a film is not positive.
        """
        restart = self.restart
        if restart is None or before is None or len(self.history) < 2:
            return None
        now = np.asarray(restart.steps[k].film)
        if not np.all(now > 0.0):
            return None
        if len(earlier) != SPLIT_FIT_FILMS - 2:
            return np.clip(now + self._interval_ratio() * (now - before), 0.5 * now, 2.0 * now)
        # the cycles worn when each film's cycle was solved: update j's cycle had the wear of the
        # j - 1 updates before it (history[j - 2].cycles, none for the first)
        u = len(self.history)
        solved_at = [float(self.history[j - 2].cycles) if j >= 2 else 0.0 for j in range(u - 3, u + 1)]
        weights = split_film_weights(solved_at, float(self.cycles))
        films = (*earlier, before, now)
        fitted = sum((w * f for w, f in zip(weights, films, strict=True)), np.zeros_like(now))
        return np.clip(fitted, 0.5 * now, 2.0 * now)

    def split_film(self) -> FloatArray | None:
        """Return the predicted film (m) before the second half of the next update's split pass.

        The film of the restart cycle's step ``CycleSolver.split_step - 1`` extrapolated as
        :meth:`warm_start` extrapolates the start film, and from the fifth update on (the
        prior's ``earlier_split_films`` known) fitted over the last four updates
        (:meth:`_extrapolated_film`).  None where it cannot be (before the third update, or a
        file without the earlier cycle's split film or with one of another step): the split
        pass then starts its second half from the restart cycle's own film there.
        """
        prior = None if self.restart is None else self.restart.prior
        k = self.solver.split_step - 1
        if prior is None or prior.split_step != k:
            return None
        return self._extrapolated_film(k, prior.split_film, prior.earlier_split_films)

    def _cycle_wear(self, rates: list[FloatArray]) -> CycleWear:
        acc = CycleWearAccumulator(self.grid, self.head_grid, self._plans)
        for k, rate in enumerate(rates):
            acc.add_step(rate, self._rotations[k], self.time_step)
        cup, head = acc.maps()
        v_cup, v_head = acc.volumes()
        return CycleWear(cup=cup, head=head, volume_cup_m3=v_cup, volume_head_m3=v_head)

    def _mobility(self, k: int, step: SteadyResult) -> FloatArray:
        """Return the wear mobility of step ``k`` where it presses (:func:`hipwear.wear.contact_mobility`).

        The one :meth:`_on_step` computed for the same result where it kept it, else afresh: the
        implicit update uses the mobility only where the pressure is above rounding level.
        """
        kept = self._run_mobilities.get(k)
        if kept is not None and kept[0] is step:
            return kept[1]
        return contact_mobility(step.pressure, step.film, self._speed(k), self.wear)

    def _implicit_maps(self, result: CycleResult, interval: int) -> tuple[FloatArray, FloatArray]:
        """Per-cycle cup and head maps of the linearly implicit update (:mod:`hipwear.wear_update`)."""
        pressures = [np.asarray(s.pressure) for s in result.steps]
        mobilities = [self._mobility(k, s) for k, s in enumerate(result.steps)]
        cup, head, correction = implicit_cycle_wear(
            pressures,
            mobilities,
            self._rotations,
            self.time_step,
            interval,
            self.solver.problem.kernel,
            self.grid,
            self.head_grid,
            self._plans,
        )
        log.info(
            "implicit update: %d contact nodes, %d CG iterations, volume x %.4f, dp %.2f to %.2f MPa",
            correction.nodes,
            correction.iterations,
            correction.volume_ratio,
            float(correction.pressure_change.min()) * 1e-6,
            float(correction.pressure_change.max()) * 1e-6,
        )
        return cup, head

    def step(self) -> Snapshot:
        """Run one geometry update (module docstring) and return its snapshot.

        Raises
        ------
        SimulationError
            The cycle failed or gave non-finite wear; the simulation stays at the last update.
        InvalidParameterError
            The simulation is already finished.
        """
        if self.finished:
            raise InvalidParameterError(
                f"the simulation is finished: {self.cycles:g} of {self.settings.cycles:g} cycles done"
            )
        t0 = time.perf_counter()
        if self._spill is not None:
            self._spill.release()  # the maps read since the last update (the results write's)
        prepare = getattr(self.solver.halves, "prepare", None)
        if (
            prepare is not None
            and self.restart is None
            and (self.settings.cycles - self.cycles > self.wear.update_interval)
        ):
            # the first update is one march; the split passes of the next begin in a worker
            # process, started now so that its interpreter starts meanwhile
            prepare()
        keep = self._continues_lineage()
        result, wear, solved = self.run_cycle(keep_preconditioners=keep)
        record = result.last
        finite = all(
            np.all(np.isfinite(a))
            for a in (wear.cup, wear.head, record.h_min_m, record.mean_pressure_pa, record.mean_film_m)
        )
        if not finite:
            raise SimulationError(
                f"update {len(self.history) + 1} (N = {self.cycles:g} cycles): non-finite film, pressure "
                "or wear in the periodic cycle",
                list(self.history),
            )
        depth_rate = max(float(np.max(wear.cup)), float(np.max(wear.head)))
        interval = self.wear.cycles_for_update(depth_rate, self.settings.cycles - self.cycles)
        if self.wear.update_scheme == "implicit":
            try:
                cup, head = self._implicit_maps(result, interval)
            except ConvergenceError as exc:
                raise SimulationError(
                    f"update {len(self.history) + 1} (N = {self.cycles:g} cycles): {exc}", list(self.history)
                ) from exc
        else:
            cup, head = wear.cup, wear.head
        if keep:
            self._lineage_updates += 1
        else:  # this update started a lineage: the state it started from
            self.lineage = LineageStart(
                len(self.history), self.restart, self.state.cup_depth.copy(), self.state.head_depth.copy()
            )
            self._lineage_updates = 1
        self.state.update(cup, head, interval)
        self._wear_gap.worn = True
        self._wear_gap.reset()
        before = self.restart
        prior = (
            None
            if before is None
            else PriorCycle.of(
                before.steps, self.solver.warm_start_step - 1, self.solver.split_step - 1, before.prior
            )
        )
        self.restart = RestartState(result.steps, record, self._cycle_volume, prior)
        seconds = (
            time.perf_counter() - t0 + (self.history[-1].seconds if self.history else self.seconds_before)
        )
        v_cup, v_head = self.state.volumes()
        d_cup, d_head = self.state.max_depths()
        snapshot = Snapshot(
            index=len(self.history) + 1,
            cycles=self.cycles,
            interval=interval,
            volume_cup_m3=v_cup,
            volume_head_m3=v_head,
            max_depth_cup_m=d_cup,
            max_depth_head_m=d_head,
            wear_depth_cup=self.state.cup_depth.copy(),
            wear_depth_head=self.state.head_depth.copy(),
            cycle=record,
            cycle_wear=wear,
            cycles_solved=solved,
            seconds=seconds,
        )
        snapshot = self.kept(snapshot)
        self.history.append(snapshot)
        return snapshot

    def kept(self, snapshot: Snapshot) -> Snapshot:
        """Return ``snapshot`` as this simulation keeps it in :attr:`history` (the same values).

        Above 129 nodes its six maps are read-only memory maps of a temporary file
        (:class:`hipwear.map_spill.MapSpill`), so 150 updates' maps (0.63 GB at 257 nodes) are not
        the process's memory; up to 129 nodes the snapshot itself.
        """
        spill = self._spill
        if spill is None:
            return snapshot
        record, wear = snapshot.cycle, snapshot.cycle_wear
        try:
            return replace(
                snapshot,
                wear_depth_cup=spill.keep(snapshot.wear_depth_cup),
                wear_depth_head=spill.keep(snapshot.wear_depth_head),
                cycle=replace(
                    record,
                    mean_pressure_pa=spill.keep(record.mean_pressure_pa),
                    mean_film_m=spill.keep(record.mean_film_m),
                ),
                cycle_wear=replace(wear, cup=spill.keep(wear.cup), head=spill.keep(wear.head)),
            )
        except OSError as exc:  # e.g. the disk of TMPDIR full: the maps stay in memory from now on
            log.warning("the history's maps stay in memory from update %d on (%s)", snapshot.index, exc)
            self._spill = None
            return snapshot

    def _continues_lineage(self) -> bool:
        """Whether the next update keeps the preconditioners of the last (module docstring).

        Yes after an update solved in one cycle, while the lineage has fewer than
        ``settings.preconditioner_lineage`` updates and the solver's memory can store any.
        """
        last = self.history[-1] if self.history else None
        return (
            0 < self._lineage_updates < self.settings.preconditioner_lineage
            and last is not None
            and last.cycles_solved == 1
            and self.lineage is not None
            and self.lineage.restart is not None
            and self.solver.memory.budget_bytes > 0
        )

    def snapshots(self) -> Iterator[Snapshot]:
        """Yield a :class:`Snapshot` after every geometry update until finished.

        Leaving the loop stops the simulation after the update in progress; it can be continued
        by calling :meth:`snapshots` again.
        """
        while not self.finished:
            yield self.step()

    def close(self) -> None:
        """End the worker process of the split passes, if one runs (:mod:`hipwear.cycle_worker`).

        Also done when the simulation is collected or the interpreter exits; a later update
        starts a new worker, with nothing stored (its results then differ from a run that kept
        it at the level of the Newton tolerance, as after a resume).
        """
        close = getattr(self.solver.halves, "close", None)
        if close is not None:
            close()

    def run(self) -> list[Snapshot]:
        """Run to ``settings.cycles`` and return all snapshots (:attr:`history`)."""
        for _ in self.snapshots():
            pass
        return self.history

    # ------------------------------------------------------------------ restoring (results files)
    def restore(
        self,
        history: list[Snapshot],
        cup_depth: FloatArray,
        head_depth: FloatArray,
        restart: RestartState,
        seconds: float,
    ) -> None:
        """Put the simulation in the state of a saved run (used by :func:`hipwear.results.load_simulation`).

        Parameters
        ----------
        history : list of Snapshot
            Updates done.
        cup_depth, head_depth : ndarray
            Accumulated wear depths (m), exactly as they were in memory.
        restart : RestartState
            The last periodic cycle.
        seconds : float
            Wall time so far (s).
        """
        cycles = history[-1].cycles if history else 0
        self.state = WearState(self.grid, self.head_grid, np.array(cup_depth), np.array(head_depth), cycles)
        self.history = [self.kept(snapshot) for snapshot in history]
        self.restart = restart
        self._cycle_volume = restart.cycle_volume_m3
        self._wear_gap.state = self.state
        self._wear_gap.worn = bool(history)
        self._wear_gap.reset()
        self.seconds_before = float(seconds)
        # nothing stored: the next update starts a lineage, as it did in the run saved
        self.lineage = None
        self._lineage_updates = 0

    def resume_state(self) -> LineageStart:
        """Return the state a results file keeps for a resume: the start of the current lineage.

        The preconditioners of a lineage's updates carry over from one to the next and are not
        saved, so a resumed run starts from the lineage's first state and repeats its updates
        (module docstring).  Where the next update starts a lineage anyway, the latest state.
        """
        start = self.lineage
        if self._continues_lineage() and start is not None:
            return start
        return LineageStart(len(self.history), self.restart, self.state.cup_depth, self.state.head_depth)
