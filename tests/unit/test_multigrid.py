"""FAS multigrid (hipwear.multigrid): transfers, smoother derivative, FAS fixed point, convergence factor."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from hipwear._kernels import relax as kern
from hipwear.ehl import SteadyProblem, SteadyResult, _prolong, _use_multigrid, solve_steady
from hipwear.errors import InvalidParameterError
from hipwear.multigrid import FASMultigrid, prolong_bilinear, restrict_full_weighting
from hipwear.params import HipParams, Numerics
from hipwear.presets import get_preset

LOAD = np.array([0.0, 3000.0, 0.0])
OMEGA = np.array([2.0, 0.0, 0.0])


def _params(grid: int, solver: str = "newton", floor: bool = True, kernel: str = "layered") -> HipParams:
    params = get_preset("head28")
    params.numerics.grid = grid
    params.numerics.solver = solver
    params.numerics.floor = floor
    params.numerics.kernel = kernel
    if kernel == "halfspace":
        params.geometry.inclination = 0.0
    return params


@cache
def _solve(grid: int, solver: str, floor: bool = True, kernel: str = "layered") -> SteadyResult:
    return solve_steady(_params(grid, solver, floor, kernel), load=LOAD, omega=OMEGA)


def test_transfers_are_exact_for_bilinear_fields() -> None:
    """Bilinear interpolation reproduces a bilinear field; full weighting keeps a linear one."""
    nc = 9
    x = np.arange(nc)[:, None] * 1.0
    y = np.arange(nc)[None, :] * 1.0
    coarse = 2.0 + 0.5 * x - 0.25 * y + 0.1 * x * y
    fine = prolong_bilinear(coarse)
    xf = np.arange(2 * nc - 1)[:, None] / 2.0
    yf = np.arange(2 * nc - 1)[None, :] / 2.0
    np.testing.assert_allclose(fine, 2.0 + 0.5 * xf - 0.25 * yf + 0.1 * xf * yf, rtol=0, atol=1e-13)
    linear = 1.0 + 3.0 * xf - 2.0 * yf
    restricted = restrict_full_weighting(linear)
    np.testing.assert_allclose(restricted[1:-1, 1:-1], linear[::2, ::2][1:-1, 1:-1], rtol=0, atol=1e-12)
    assert np.all(restricted[[0, -1], :] == 0.0) and np.all(restricted[:, [0, -1]] == 0.0)


@pytest.mark.parametrize("scheme", ["first_order", "second_order"])
def test_smoother_derivative_matches_a_difference_of_the_residual(scheme: str) -> None:
    """dr_ij/dP_ij with the elastic film change of the stencil's films, against a finite difference."""
    params = _params(65)
    params.numerics.wedge_scheme = scheme
    prob = SteadyProblem(params, LOAD, np.array([2.0, 0.3, 0.5]))
    res = solve_steady(params, problem=prob)
    pressure = res.pressure / prob.p_scale
    film = prob.film(pressure, res.eccentricity_m / prob.clearance)
    coef = prob.operator._coefficients()
    w, c = 2, prob.grid.n - 1
    window = np.ascontiguousarray(prob.influence[c - w : c + w + 1, c - w : c + w + 1])
    for i, j in [(32, 16), (20, 30), (40, 10), (33, 17), (45, 50)]:
        analytic, poiseuille = kern.semi_diagonal(pressure, film, *coef, window, w, i, j)
        step = 1e-6 * max(pressure[i, j], 1.0)
        p2, h2 = pressure.copy(), film.copy()
        p2[i, j] += step
        kern._apply_local(h2, window, w, i, j, step)
        r1 = kern.node_residual(p2, h2, h2, *coef, i, j)
        r0 = kern.node_residual(pressure, film, film, *coef, i, j)
        assert analytic == pytest.approx((r1 - r0) / step, rel=1e-4)
        assert poiseuille > 0.0 and analytic < 0.0


def test_the_converged_solution_is_a_fixed_point_of_the_cycle() -> None:
    """FAS consistency: a V-cycle from the Newton solution leaves it there (merit stays ~1e-10).

    The Newton solve is asked for 1e-11 (the default 1e-8 stops at about 3e-10 since its last
    GMRES solve is only as accurate as the convergence test needs, ``hipwear.newton.gmres_forcing``)."""
    params = _params(129, "newton")
    params.numerics.tolerance = 1e-11
    newton = solve_steady(params, load=LOAD, omega=OMEGA)
    prob = SteadyProblem(_params(129), LOAD, OMEGA)
    mg = FASMultigrid(prob)
    pressure, ecc = _prolong(newton, prob)
    before, _, film = mg.merit(pressure, ecc)
    pressure, ecc = mg.cycle(pressure, ecc, 0, film)
    after, load_error, _ = mg.merit(pressure, ecc)
    assert before < 1e-10
    assert after < 1e-8
    assert load_error < 1e-8


@pytest.mark.parametrize(("floor", "kernel"), [(True, "layered"), (False, "halfspace")])
def test_multigrid_convergence_factor_per_cycle(floor: bool, kernel: str) -> None:
    """Issue 2, acceptance 5: the V-cycle contracts the residual by at least 2x per cycle.

    Head 28, 3000 N, 2 rad/s, 129 nodes, from the 65-node solution (CLI defaults: layered, 45 deg,
    floor; and the reference case: half-space, 0 deg, no floor).  Guaranteed bound: every cycle
    <= 0.5; measured 0.22-0.37 (floor) and 0.27-0.44 (no floor), 14 and 16 cycles to 1e-8.
    """
    params = _params(129, floor=floor, kernel=kernel)
    prob = SteadyProblem(params, LOAD, OMEGA)
    coarse = _solve(65, "newton", True, kernel)
    pressure, ecc = _prolong(coarse, prob)
    out = FASMultigrid(prob).solve(pressure, ecc, tol=1e-8, load_tol=1e-6, max_cycles=25)
    assert out.converged, out.merits
    assert out.reason == "converged"
    assert out.cycles <= 20
    assert max(out.convergence_factors) <= 0.5, out.convergence_factors
    assert out.merits[-1] <= 1e-8


def test_multigrid_solve_matches_newton_at_129_nodes() -> None:
    """solve_steady with solver = multigrid: the same film and pressure as Newton, to 1e-5."""
    newton = _solve(129, "newton")
    mg = _solve(129, "multigrid")
    assert mg.converged and mg.multigrid_cycles > 0
    assert mg.residual_reduction <= 1e-8 and mg.load_error <= 1e-6
    assert mg.h_central_m == pytest.approx(newton.h_central_m, rel=1e-5)
    assert mg.h_min_m == pytest.approx(newton.h_min_m, rel=1e-5)
    assert mg.p_max_pa == pytest.approx(newton.p_max_pa, rel=1e-5)
    np.testing.assert_allclose(mg.eccentricity_m, newton.eccentricity_m, rtol=0, atol=1e-6 * 1e-6)
    record = mg.to_json_dict()
    assert record["multigrid_cycles"] == mg.multigrid_cycles
    assert _solve(129, "newton").to_json_dict()["multigrid_cycles"] == 0


def test_second_order_wedge_by_defect_correction_matches_newton() -> None:
    """A minmod-limited second-order wedge (finest grid) under the cycles: Newton's solution, to 1e-5.

    The smoother and the coarse grids use the first-order wedge; the finest grid's right-hand
    side r_1(P) - r_2(P) is reset before every smoothing step (defect correction).  Before it the
    limited scheme's Gauss-Seidel sweeps diverged to inf at 257 nodes in the first cycle.  Head 36,
    half-space, no floor, 129 nodes (the Head 28 and floored starts go to Newton: mostly floored).
    The solution of the problem is a fixed point of the cycle (merit stays below 1e-8).
    """
    results = {}
    for solver in ("newton", "multigrid"):
        params = get_preset("head36")
        params.numerics.param.update(
            grid=129, solver=solver, floor=False, kernel="halfspace", wedge_scheme="second_order_limited"
        )
        params.geometry.inclination = 0.0
        results[solver] = solve_steady(params, load=LOAD, omega=OMEGA)
    newton, mg = results["newton"], results["multigrid"]
    assert mg.converged and mg.multigrid_cycles > 0 and mg.residual_reduction <= 1e-8
    assert mg.h_central_m == pytest.approx(newton.h_central_m, rel=1e-5)
    assert mg.h_min_m == pytest.approx(newton.h_min_m, rel=1e-5)
    assert mg.p_max_pa == pytest.approx(newton.p_max_pa, rel=1e-5)
    prob = SteadyProblem(params, LOAD, OMEGA)
    cycles = FASMultigrid(prob)
    assert cycles.levels[0].defect_correction and not cycles.levels[1].defect_correction
    assert cycles.levels[1].prob.operator.upwind_order == 0
    pressure, ecc = _prolong(newton, prob)
    before, _, film = cycles.merit(pressure, ecc)
    pressure, ecc = cycles.cycle(pressure, ecc, 0, film)
    after, load_error, _ = cycles.merit(pressure, ecc)
    assert before < 1e-8 and after < 1e-8 and load_error < 1e-8


def test_multigrid_needs_a_power_of_two_grid_above_the_coarsest() -> None:
    prob = SteadyProblem(_params(65), LOAD, OMEGA)
    with pytest.raises(InvalidParameterError, match="2\\*\\*k \\+ 1 nodes above 65"):
        FASMultigrid(prob)
    with pytest.raises(InvalidParameterError, match="SteadyProblem"):
        FASMultigrid("not a problem")
    with pytest.raises(ValueError, match="solver"):
        Numerics(solver="fas")


def test_small_grids_and_time_steps_stay_with_newton() -> None:
    """At 65 nodes (the coarsest level) solver = multigrid solves by Newton; time steps always do."""
    result = _solve(65, "multigrid")
    assert result.converged and result.multigrid_cycles == 0
    assert result.h_central_m == pytest.approx(_solve(65, "newton").h_central_m, rel=1e-12)
    params = _params(129, "multigrid")
    assert _use_multigrid(SteadyProblem(params, LOAD, OMEGA))
    assert not _use_multigrid(SteadyProblem(params, LOAD, OMEGA, time_step=0.01))
    # auto (the default): Newton at 129 nodes, the multigrid from 257
    auto = get_preset("head28")
    assert auto.numerics.solver == "auto"
    assert not _use_multigrid(SteadyProblem(auto, LOAD, OMEGA, grid_nodes=129))
    assert _use_multigrid(SteadyProblem(auto, LOAD, OMEGA, grid_nodes=257))


def test_a_mostly_floored_contact_goes_to_newton() -> None:
    """Where the coarse start carries most of the load on the floor, the cycles are skipped.

    1000 N at 0.5 rad/s: the film sits on the 20 nm floor over most of the contact (a first-kind
    integral equation there, as in dry contact, which the point smoother does not reduce).
    """
    params = _params(129, "multigrid")
    result = solve_steady(params, load=np.array([0.0, 1000.0, 0.0]), omega=np.array([0.5, 0.0, 0.0]))
    assert result.converged and result.multigrid_cycles == 0
    assert result.floor_fraction > 0.5
