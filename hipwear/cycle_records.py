"""Diagnostics of computed gait cycles: per-step series, time-averaged maps, periodicity rule.

Produced by :class:`hipwear.transient.CycleSolver` (re-exported there); SI units.  The
periodicity rule is described in the :mod:`hipwear.transient` module docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .ehl import SteadyResult
from .grid import CupGrid, FloatArray

__all__ = ["CycleRecord", "CycleResult", "periodicity_change", "state_defect"]

_FLOOR_BAND = 1e-3  # h_min within 0.1 % of h_0 counts as "on the floor"


@dataclass(frozen=True)
class CycleRecord:
    """Per-step diagnostics and time-averaged maps of one computed gait cycle (SI units).

    Attributes
    ----------
    index : int
        Cycle number, 0 for the first (cold) cycle.
    t : ndarray, shape (n_steps,)
        Step times within the cycle (s).
    h_min_m, h_central_m, p_max_pa : ndarray, shape (n_steps,)
        Minimum film, film at the node nearest the load direction (model.md 10.1) and peak
        pressure at each step (m, m, Pa).
    eccentricity_m : ndarray, shape (n_steps, 3)
        Head-centre position e (m), cup frame.
    load_error, floor_fraction : ndarray, shape (n_steps,)
        |F - F_p|/|F| and the load fraction carried by floor nodes.
    iterations : ndarray of int, shape (n_steps,)
        Newton iterations of each step.
    step_seconds : ndarray, shape (n_steps,)
        Solve time of each step (s).
    mean_pressure_pa, mean_film_m : ndarray, shape (n, n)
        Time averages over the steps (equal steps: arithmetic means) of p (Pa) and h (m).
    section_phi_deg : ndarray, shape (n,)
        phi (deg) along the central cross-section theta = 90 deg (model.md 1.3).
    section_pressure_pa, section_film_m : ndarray, shape (n,)
        The time-averaged pressure and film along that section.
    change : float
        Largest relative step-wise change against the previous cycle under the periodicity rule
        (module docstring); NaN for the first cycle.
    state_defect : float
        Largest relative film change between the state the cycle started from (the film before
        its step 0, H^{n-1} of that step) and its last step (:func:`state_defect`); NaN when the
        cycle started from a steady solution instead.
    """

    index: int
    t: FloatArray
    h_min_m: FloatArray
    h_central_m: FloatArray
    p_max_pa: FloatArray
    eccentricity_m: FloatArray
    load_error: FloatArray
    floor_fraction: FloatArray
    iterations: np.ndarray
    step_seconds: FloatArray
    mean_pressure_pa: FloatArray = field(repr=False)
    mean_film_m: FloatArray = field(repr=False)
    section_phi_deg: FloatArray = field(repr=False)
    section_pressure_pa: FloatArray = field(repr=False)
    section_film_m: FloatArray = field(repr=False)
    change: float = math.nan
    state_defect: float = math.nan

    @classmethod
    def from_steps(cls, index: int, t: FloatArray, steps: list[SteadyResult]) -> CycleRecord:
        """Collect the diagnostics of one cycle's converged steps (``steps[k]`` at ``t[k]``)."""
        grid = steps[0].grid
        mean_p = np.mean([s.pressure for s in steps], axis=0)
        mean_h = np.mean([s.film for s in steps], axis=0)
        i = grid.central_section()
        return cls(
            index=index,
            t=np.asarray(t, dtype=float),
            h_min_m=np.array([s.h_min_m for s in steps]),
            h_central_m=np.array([s.h_central_m for s in steps]),
            p_max_pa=np.array([s.p_max_pa for s in steps]),
            eccentricity_m=np.array([s.eccentricity_m for s in steps]),
            load_error=np.array([s.load_error for s in steps]),
            floor_fraction=np.array([s.floor_fraction for s in steps]),
            iterations=np.array([s.iterations for s in steps], dtype=np.int64),
            step_seconds=np.array([s.seconds for s in steps]),
            mean_pressure_pa=mean_p,
            mean_film_m=mean_h,
            section_phi_deg=np.degrees(grid.phi),
            section_pressure_pa=mean_p[i].copy(),
            section_film_m=mean_h[i].copy(),
        )

    @property
    def seconds(self) -> float:
        """Total solve time of the cycle's steps (s)."""
        return float(self.step_seconds.sum())

    def mean_h_central_m(self, t_max: float | None = None) -> float:
        """Return the mean central film (m) over the steps with t <= ``t_max`` (s; None: all)."""
        mask = np.ones(self.t.size, dtype=bool) if t_max is None else self.t <= t_max + 1e-12
        return float(self.h_central_m[mask].mean())


def periodicity_change(previous: CycleRecord, current: CycleRecord, floor_m: float | None) -> float:
    """Return the periodicity measure of ``current`` against ``previous`` (module docstring).

    Parameters
    ----------
    previous, current : CycleRecord
        Consecutive cycles on the same steps.
    floor_m : float or None
        Boundary-film floor h_0 (m), None when the floor is off.

    Returns
    -------
    float
        max over steps of |h_min^k - h_min^{k-1}| / h_min^{k-1}, and at the steps where h_min is
        on the floor in both cycles also of the same measure for h_c.
    """
    rel_min = np.abs(current.h_min_m - previous.h_min_m) / np.abs(previous.h_min_m)
    if floor_m is not None:
        band = floor_m * (1.0 + _FLOOR_BAND)
        pinned = (current.h_min_m <= band) & (previous.h_min_m <= band)
        rel_c = np.abs(current.h_central_m - previous.h_central_m) / np.abs(previous.h_central_m)
        rel_min = np.where(pinned, np.maximum(rel_min, rel_c), rel_min)
    return float(rel_min.max())


def state_defect(start: SteadyResult, end: SteadyResult) -> float:
    """Return max |H_end - H_start| / H_start over the interior nodes (films of one grid).

    ``start`` is the state a cycle started from (the step before its step 0) and ``end`` its
    last step, the state the next cycle would start from.  The backward-Euler march carries
    nothing else from one step to the next, so a small defect means the cycle reproduces its
    own start: the next cycle would repeat it (to the defect's effect on the films).
    """
    h0 = start.film[1:-1, 1:-1]
    h1 = end.film[1:-1, 1:-1]
    return float(np.max(np.abs(h1 - h0) / np.abs(h0)))


@dataclass(frozen=True)
class CycleResult:
    """Outcome of :meth:`CycleSolver.run`: every computed cycle, the last one periodic.

    Attributes
    ----------
    cycles : tuple of CycleRecord
        All computed cycles, first (cold) to last.
    steps : tuple of SteadyResult
        The solutions of the last cycle's steps (the warm start of the next run, and the
        fields the wear integration needs); their ``deformation`` is None (not kept: memory),
        but for a steady start taken as step 0.
    grid : CupGrid
        The cup grid.
    periodic : bool
        Whether the last cycle met the periodicity rule.
    seconds : float
        Wall time of the run, the steady start included (s).
    profile : str
        Gait profile name.
    """

    cycles: tuple[CycleRecord, ...]
    steps: tuple[SteadyResult, ...] = field(repr=False)
    grid: CupGrid = field(repr=False)
    periodic: bool
    seconds: float
    profile: str = "custom"

    @property
    def last(self) -> CycleRecord:
        """The last (periodic, when ``periodic``) cycle."""
        return self.cycles[-1]

    @property
    def cycles_to_periodic(self) -> int:
        """Cycles computed until the periodicity rule held (all computed cycles)."""
        return len(self.cycles)

    def to_json_dict(self) -> dict[str, Any]:
        """Return the CLI's JSON record: per-step lists of the last cycle and scalars (issue 3)."""
        last = self.last
        return {
            "t": last.t.tolist(),
            "h_min_nm": (last.h_min_m * 1e9).tolist(),
            "h_central_nm": (last.h_central_m * 1e9).tolist(),
            "p_max_MPa": (last.p_max_pa * 1e-6).tolist(),
            "load_error": last.load_error.tolist(),
            "eccentricity_um": (last.eccentricity_m * 1e6).tolist(),
            "floor_fraction": last.floor_fraction.tolist(),
            "iterations": last.iterations.tolist(),
            "cycles_to_periodic": self.cycles_to_periodic,
            "periodic": self.periodic,
            "periodicity_change": [c.change for c in self.cycles],
            "state_defect": [c.state_defect for c in self.cycles],
            "mean_h_central_nm": last.mean_h_central_m() * 1e9,
            "mean_h_central_stance_nm": last.mean_h_central_m(0.6) * 1e9,
            "max_p_MPa": float(last.p_max_pa.max()) * 1e-6,
            "grid": self.grid.n,
            "n_steps": int(last.t.size),
            "profile": self.profile,
            "seconds": self.seconds,
        }
