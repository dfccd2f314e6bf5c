"""FAS multigrid at 257 nodes (issue 2, acceptance 5 and 7): convergence factor and agreement with Newton."""

from __future__ import annotations

import numpy as np
import pytest

from hipwear.ehl import SteadyResult, solve_steady
from hipwear.presets import get_preset

pytestmark = pytest.mark.slow


def _solve(solver: str, preset: str, kernel: str, inclination: float, floor: bool) -> SteadyResult:
    params = get_preset(preset)
    params.numerics.grid = 257
    params.numerics.solver = solver
    params.numerics.kernel = kernel
    params.numerics.floor = floor
    params.geometry.inclination = inclination
    return solve_steady(params, load=np.array([0.0, 3000.0, 0.0]), omega=np.array([2.0, 0.0, 0.0]))


@pytest.mark.parametrize(
    ("preset", "kernel", "inclination", "floor"),
    [("head28", "layered", 45.0, True), ("head36", "halfspace", 0.0, False)],
)
def test_cold_start_by_cycles_alone_with_a_factor_below_one_half(
    preset: str, kernel: str, inclination: float, floor: bool
) -> None:
    """The cycles alone reach the Newton tolerance (no Newton step), each cycle at least 2x.

    Measured (session 9): Head 28 CLI defaults 0.21-0.29 per cycle after the first, 11 cycles;
    Head 36 half-space without floor: 11 cycles.  h_c, h_min and p_max agree with Newton to 1e-5.
    """
    mg = _solve("multigrid", preset, kernel, inclination, floor)
    assert mg.converged and mg.iterations == 0 and 0 < mg.multigrid_cycles <= 20
    assert mg.residual_reduction <= 1e-8 and mg.load_error <= 1e-6
    history = np.array(mg.history)
    factors = history[2:] / history[1:-1]  # after the first cycle (the start's interpolation error)
    assert np.all(factors <= 0.5), factors
    newton = _solve("newton", preset, kernel, inclination, floor)
    assert mg.h_central_m == pytest.approx(newton.h_central_m, rel=1e-5)
    assert mg.h_min_m == pytest.approx(newton.h_min_m, rel=1e-5)
    assert mg.p_max_pa == pytest.approx(newton.p_max_pa, rel=1e-5)


def test_limited_second_order_wedge_by_cycles_matches_newton() -> None:
    """The minmod-limited second-order wedge at 257 nodes (Head 28, CLI defaults) by defect correction.

    Before session 10 this solve diverged to inf in the first cycle (the smoother ran on the
    second-order faces) and ended in a singular sparse factorisation.  Measured (session 10):
    20 cycles, factor 0.35-0.5 (the outer defect-correction iteration), h_c 28.710 nm as Newton's.
    """
    results = {}
    for solver in ("multigrid", "newton"):
        params = get_preset("head28")
        params.numerics.param.update(grid=257, solver=solver, wedge_scheme="second_order_limited")
        results[solver] = solve_steady(params, load=np.array([0.0, 3000.0, 0.0]), omega=np.array([2.0, 0, 0]))
    mg, newton = results["multigrid"], results["newton"]
    assert mg.converged and mg.iterations == 0 and 0 < mg.multigrid_cycles <= 30
    assert mg.residual_reduction <= 1e-8 and mg.load_error <= 1e-6
    assert mg.h_central_m == pytest.approx(newton.h_central_m, rel=1e-5)
    assert mg.h_min_m == pytest.approx(newton.h_min_m, rel=1e-5)
    assert mg.p_max_pa == pytest.approx(newton.p_max_pa, rel=1e-5)
