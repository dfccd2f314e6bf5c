"""Benchmarks of the Newton linearisation's Jacobian parts (session 38): not timed tests.

Run with ``pytest tests/benchmarks/test_bench_kernels.py --benchmark-only``.  One
:meth:`hipwear.reynolds.ReynoldsOperator.jacobian_reduced` call, as every Newton direction of a
steady solve or a gait-cycle time step makes it: dr/dP in the reduced numbering and dr/dH in
compressed rows, for the fluid rows.  The state is a smooth Hertz-like contact (a pressure cap
over the central third of the cup grid, a film growing with the square of the distance from its
centre) with the limited second-order wedge of the CLI defaults; the rows are three quarters of
the interior nodes (a contact's fluid rows; the kernel's cost per row does not depend on the
state).  ``HIPWEAR_THREADS=1`` gives the one-core figures.  Session 38, one thread, a 257-node
run on the machine beside it, medians: 65 / 129 / 257 nodes 0.33 / 2.38 / 8.3-9.5 ms; the code
before (a worktree of cf1e6de) 0.81-0.83 / 7.3-7.6 / 28.2-29.4 ms.
"""

from __future__ import annotations

import numpy as np
import pytest

from hipwear.grid import CupGrid
from hipwear.reynolds import ReynoldsOperator


@pytest.mark.parametrize("grid", [65, 129, 257])
def test_bench_jacobian_reduced(benchmark: pytest.FixtureRequest, grid: int) -> None:
    """One linearisation's Jacobian parts (the fluid rows of a contact)."""
    n = grid
    op = ReynoldsOperator(
        CupGrid(n, np.radians(45.0), 0.014),
        np.array([2.0, 0.3, 0.1]),
        time_step=0.012,
        second_order=True,
        limiter=True,
    )
    x = np.linspace(-1.0, 1.0, n)
    r2 = x[:, None] ** 2 + x[None, :] ** 2
    pressure = 5.0 * np.sqrt(np.maximum(0.0, 1.0 - 9.0 * r2))
    film = 0.4 + 3.0 * r2
    i, j = np.meshgrid(np.arange(1, n - 1), np.arange(1, n - 1), indexing="ij")
    interior = (i * n + j).ravel()
    rng = np.random.default_rng(3)
    positions = np.sort(rng.choice(interior.size, size=3 * interior.size // 4, replace=False))
    to_red = -np.ones(n * n, dtype=np.int64)
    to_red[interior] = np.arange(interior.size)
    rows = interior[positions]

    def run() -> object:
        return op.jacobian_reduced(pressure, film, rows, to_red, positions)

    (rows_red, _, _), d_h = benchmark(run)
    benchmark.extra_info["rows"] = int(rows.size)
    benchmark.extra_info["film_entries"] = int(d_h.nnz)
    assert rows_red.size > 4 * rows.size and d_h.shape == (rows.size, n * n)
