"""Benchmarks of the steady EHL solve (issue 2, acceptance 7): not timed tests, no assertions on time.

Run with ``pytest tests/benchmarks --benchmark-only``.  Kernels are prebuilt and numba is warm
(a 33-node solve runs first), so the figures are solve time only, as ``hipwear steady`` reports.
Head 28, 3000 N, 2 rad/s, layered kernel, 45 deg inclination, floor on (the CLI defaults).
Grids above 129 nodes use the semi-system preconditioner (no dense contact block), 513 included.
Each grid runs with both steady solvers (``Numerics.solver``: Newton and the FAS multigrid).
From 257 nodes the smoother, the deformation FFT and the row scaling use both cores
(``hipwear._parallel``); ``HIPWEAR_THREADS=1 pytest tests/benchmarks --benchmark-only`` gives the
one-core figures (session 10: 257 nodes 3.27 s against 2.44-2.64 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from hipwear.ehl import SteadyProblem, solve_steady
from hipwear.presets import get_preset


def _problem(grid: int, solver: str = "newton") -> SteadyProblem:
    params = get_preset("head28")
    params.numerics.grid = grid
    params.numerics.solver = solver
    return SteadyProblem(params, np.array([0.0, 3000.0, 0.0]), np.array([2.0, 0.0, 0.0]))


@pytest.fixture(scope="module", autouse=True)
def _warm_numba() -> None:
    warm = _problem(33)
    solve_steady(warm.params, problem=warm)


@pytest.mark.parametrize("solver", ["newton", "multigrid"])
@pytest.mark.parametrize("grid", [129, 257, 513])
def test_bench_steady_cold_start(benchmark: pytest.FixtureRequest, grid: int, solver: str) -> None:
    """Cold-start steady solve (grid sequencing, or the multigrid's coarse start, included)."""
    problem = _problem(grid, solver)

    def run() -> object:
        return solve_steady(problem.params, problem=problem)

    result = benchmark.pedantic(run, rounds=1 if grid > 129 else 3, iterations=1)
    benchmark.extra_info["work_units"] = result.work_units
    benchmark.extra_info["iterations"] = result.iterations
    benchmark.extra_info["multigrid_cycles"] = result.multigrid_cycles
    benchmark.extra_info["h_central_nm"] = result.h_central_m * 1e9
    assert result.converged
