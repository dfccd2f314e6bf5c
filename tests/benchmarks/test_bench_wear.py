"""Benchmark of the full wear run (issue 4, acceptance 8): not a timed test, no assertions on time.

Run with ``pytest tests/benchmarks/test_bench_wear.py --benchmark-only -k 65`` (or 129, 257).
Head 28, ProSim, 100 steps, layered kernel, 45 deg cup, floor on, k_w = 1.3e-9 mm^3/(N m),
15 million cycles in updates of 1e5 (150 updates), the numba cache warm (a short run first).
Goals on the 2-core machines: 65 nodes in 60 s, 129 in 5 min, 257 in 20 min; peak memory at 257
under 2 GB.  The extra info records the cycles solved, the volumes and the peak resident memory.
"""

from __future__ import annotations

import resource

import pytest

from hipwear.presets import get_preset
from hipwear.simulation import Simulation
from hipwear.wear_params import RunSettings, WearLaw


@pytest.mark.parametrize("grid", [65, 129, 257])
def test_bench_wear_15_million_cycles(benchmark: pytest.FixtureRequest, grid: int) -> None:
    params = get_preset("head28")
    params.numerics.grid = grid
    Simulation(params, WearLaw(), RunSettings(cycles=100_000, steps=100)).step()  # warm caches

    def run() -> Simulation:
        sim = Simulation(params, WearLaw(), RunSettings(cycles=15_000_000, steps=100))
        sim.run()
        return sim

    sim = benchmark.pedantic(run, rounds=1, iterations=1)
    assert sim.finished
    last = sim.history[-1]
    assert abs(last.volume_cup_m3 - last.volume_head_m3) < 0.01 * last.volume_cup_m3
    benchmark.extra_info["cycles_solved"] = sum(s.cycles_solved for s in sim.history)
    benchmark.extra_info["volume_cup_mm3"] = last.volume_cup_m3 * 1e9
    benchmark.extra_info["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
