"""Benchmark of one periodic gait cycle (issue 3): not a timed test, no assertions on time.

Run with ``pytest tests/benchmarks/test_bench_cycle.py --benchmark-only``.  Head 28, ProSim,
100 steps, layered kernel, 45 deg cup, floor on.  Setup (not timed): the kernel is built and a
cold run makes the cycle periodic.  Timed: one more cycle of 100 steps, each warm-started from
the same step of the periodic cycle (``CycleSolver.advance_cycle``).  Two variants:

- ``stored``: the factorised preconditioners of the periodic cycle's steps are reused
  (:class:`hipwear.ehl.SolveMemory`): every cycle after the first of a run (cold start or wear
  update), i.e. the march's steady state.
- ``cleared``: nothing stored, every step builds its preconditioner: the first cycle after a
  wear update (``CycleSolver.run`` clears the memory, so a resumed run repeats an uninterrupted
  one).

Goals: 2 s (65 nodes) and 8 s (129 nodes) per cycle.
"""

from __future__ import annotations

import numpy as np
import pytest

from hipwear.ehl import SteadyResult
from hipwear.gait import load_profile
from hipwear.presets import get_preset
from hipwear.transient import CycleSolver


@pytest.mark.parametrize("memory", ["stored", "cleared"])
@pytest.mark.parametrize("grid", [65, 129])
def test_bench_periodic_cycle_warm(benchmark: pytest.FixtureRequest, grid: int, memory: str) -> None:
    params = get_preset("head28")
    params.numerics.grid = grid
    solver = CycleSolver(params, load_profile("prosim"), 100)
    periodic = solver.run()
    if memory == "cleared":
        solver.memory.clear()
    benchmark.extra_info["stored_MB"] = solver.memory.nbytes / 1e6

    def run() -> list[SteadyResult]:
        return solver.advance_cycle(periodic.steps[-1], periodic.steps)

    steps = benchmark.pedantic(run, rounds=1, iterations=1)
    h_c = np.array([s.h_central_m for s in steps])
    np.testing.assert_allclose(h_c, periodic.last.h_central_m, rtol=0.01)
    benchmark.extra_info["newton_iterations_per_step"] = float(np.mean([s.iterations for s in steps]))
    benchmark.extra_info["solve_seconds"] = float(sum(s.seconds for s in steps))
    benchmark.extra_info["cold_run_seconds"] = periodic.seconds
    benchmark.extra_info["cold_run_cycles"] = periodic.cycles_to_periodic
