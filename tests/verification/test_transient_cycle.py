"""Films over the ProSim gait cycle before wear (model.md 10.1; issue 3 acceptance), slow.

65 nodes, 100 steps (Dt = 0.01 s), layered kernel, 45 deg cup, floor on, exact kinematics; each
cycle solve is computed once per module.  Run with ``pytest --runslow``.  Measured (2 cores):

* Head 28: periodic after 3 cycles; h_c 33.2-46.8 nm, h_min 20.0 (floor)-28.4 nm, p_max up to
  44.4 MPa; cycle-mean h_c 38.5 nm = 0.99 x the 39 nm Hamrock-Dowson estimate (stance mean
  37.0 nm = 0.95 x).
* Head 36: periodic after 3 cycles; h_c 45.7-68.9 nm, h_min 20.0-40.9 nm, p_max up to 35.0 MPa;
  cycle-mean h_c 54.3 nm = 0.95 x 57 nm (stance mean 51.2 nm = 0.90 x).
* Head 36 / Head 28 central film at the stance steps (t <= 0.6 s): at least 1.35.
* Head 28, 200 steps: cycle-mean h_c 38.0 nm (-1.3 %), stance mean 36.4 nm (-1.8 %), max p_max
  44.36 MPa (-0.04 %).  129 nodes (grid sequencing: the 65-node periodic cycle first, 3
  cycles, then 3 cycles on 129 nodes, 140 s in all): cycle-mean h_c 39.5 nm (+2.5 %),
  stance mean 39.1 nm (+5.5 %: the stance film is the less grid-converged), max p_max 44.37 MPa
  (-0.01 %); h_c 34.0-45.3 nm, h_min 20.0-33.7 nm.

Why near 1 x HD where the steady model gives ~0.7 x (model.md 10.4, 10.7): the layered kernel
(+7-10 %), squeeze action (the film lags the falling load and is thicker in swing) and the
steady HD estimate being evaluated at the stance's instantaneous speed, which is often well
below the 2 rad/s of the reference table.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from hipwear.gait import load_profile
from hipwear.presets import get_preset
from hipwear.transient import CycleResult, CycleSolver

pytestmark = pytest.mark.slow

HD_MEAN_CENTRAL_NM = {"head28": 39.0, "head36": 57.0}  # model.md 10.1


@cache
def _cycle(preset: str, grid: int = 65, steps: int = 100) -> CycleResult:
    params = get_preset(preset)
    params.numerics.grid = grid
    return CycleSolver(params, load_profile("prosim"), steps).run()


@pytest.mark.parametrize("preset", ["head28", "head36"])
def test_cold_cycle_is_periodic_and_load_balanced(preset: str) -> None:
    result = _cycle(preset)
    assert result.periodic and result.cycles_to_periodic <= 3
    for record in result.cycles:
        assert record.load_error.max() <= 1e-3


@pytest.mark.parametrize("preset", ["head28", "head36"])
def test_cycle_mean_central_film_within_the_band_of_model_md_10_1(preset: str) -> None:
    """0.5-1.3 x the quasi-static Hamrock-Dowson estimate; measured 0.99 (28) and 0.95 (36)."""
    ratio = _cycle(preset).last.mean_h_central_m() * 1e9 / HD_MEAN_CENTRAL_NM[preset]
    assert 0.5 <= ratio <= 1.3, ratio


def test_head36_has_the_thicker_central_film_at_every_stance_step() -> None:
    """h_c larger at every stance step; h_min never smaller, except where both sit on the 20 nm
    floor: there both equal h_0 to the Newton tolerance, which holds a floor node's film to
    about 1e-4 nm (measured: 19.99992 nm for Head 36 against 19.999996 nm for Head 28 at t = 0.14 s),
    so "on the floor" is |h - h_0| < 1e-3 nm."""
    small, large = _cycle("head28").last, _cycle("head36").last
    stance = small.t <= 0.6 + 1e-12
    assert np.all(large.h_central_m[stance] > small.h_central_m[stance])
    floor = get_preset("head28").numerics.floor_thickness_m
    h36, h28 = large.h_min_m[stance], small.h_min_m[stance]
    both_on_floor = (np.abs(h36 - floor) < 1e-12) & (np.abs(h28 - floor) < 1e-12)
    assert np.all((h36 >= h28) | both_on_floor)
    assert large.p_max_pa.max() < small.p_max_pa.max()


def test_time_step_convergence_200_vs_100_steps() -> None:
    """Cycle-mean h_c and cycle-max p_max change by < 3 % from 100 to 200 steps (Head 28);
    measured -1.3 % and -0.04 %."""
    coarse, fine = _cycle("head28").last, _cycle("head28", steps=200).last
    assert fine.mean_h_central_m() == pytest.approx(coarse.mean_h_central_m(), rel=0.03)
    assert fine.p_max_pa.max() == pytest.approx(coarse.p_max_pa.max(), rel=0.03)


def test_cold_cycle_on_129_nodes_is_periodic_within_three_cycles() -> None:
    """Grid sequencing (the 65-node periodic cycle as warm starts) keeps the fine cold start at
    3 cycles; started from the fine steady solution it needed 4 and 757 s (measured)."""
    result = _cycle("head28", grid=129)
    assert result.periodic and result.cycles_to_periodic <= 3
    for record in result.cycles:
        assert record.load_error.max() <= 1e-3


def test_grid_convergence_129_vs_65_nodes() -> None:
    """Cycle-mean h_c and cycle-max p_max change by < 3 % from 65 to 129 nodes (Head 28);
    measured +2.5 % and -0.01 % (h_c close to the bound; model.md 10.7 quotes about 1 % per
    refinement for the steady h_c)."""
    coarse, fine = _cycle("head28").last, _cycle("head28", grid=129).last
    assert fine.mean_h_central_m() == pytest.approx(coarse.mean_h_central_m(), rel=0.03)
    assert fine.p_max_pa.max() == pytest.approx(coarse.p_max_pa.max(), rel=0.03)
