"""Steady EHL solver: invariants, named errors, convergence rate, warm start (small grids)."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from hipwear.ehl import CAVITATED, FLOOR, FLUID, SteadyProblem, SteadyResult, node_kinds, solve_steady
from hipwear.errors import FilmCollapseError, InvalidParameterError
from hipwear.params import OperatingPoint
from hipwear.presets import get_preset


@cache
def _solve(grid: int, floor: bool, kernel: str = "layered", inclination: float = 45.0) -> SteadyResult:
    params = get_preset("head28")
    params.numerics.grid = grid
    params.numerics.floor = floor
    params.numerics.kernel = kernel
    params.geometry.inclination = inclination
    return solve_steady(params, OperatingPoint(load=3000.0, omega=2.0))


def _prolonged(grid: int):
    """The Newton tests' set-up: a fresh Head 28 problem at 3 kN, 2 rad/s (floor on), a Newton
    solver for it, and the iterate of the converged solution (:func:`_solve`) taken onto it."""
    from hipwear.ehl import _prolong
    from hipwear.newton import NewtonSolver
    from hipwear.steady_problem import row_scaling

    result = _solve(grid, True)
    params = get_preset("head28")
    params.numerics.grid = grid
    prob = SteadyProblem(params, np.array([0.0, 3000.0, 0.0]), np.array([2.0, 0.0, 0.0]))
    solver = NewtonSolver(prob)
    pressure, ecc = _prolong(result, prob)
    it = solver.evaluate(pressure, ecc, row_scaling(prob, pressure, prob.film(pressure, ecc)))
    return prob, solver, it


def test_smoke_steady_33_grid_balances_load_and_respects_the_floor() -> None:
    """Converges from a cold start; p >= 0, h >= h_0, load error below 1e-4 (issue 2, acc. 5)."""
    result = _solve(33, True)
    assert result.converged
    assert result.load_error < 1e-4
    assert result.residual_reduction < 1e-6
    assert np.all(np.isfinite(result.pressure)) and np.all(result.pressure >= 0.0)
    interior = result.film[1:-1, 1:-1]
    assert interior.min() >= 20e-9 * (1 - 1e-6)
    assert result.pressure[0].max() == 0.0 and result.pressure[:, -1].max() == 0.0
    # the contact sits at the superior point, far from the rim at 45 deg inclination
    i, j = np.unravel_index(np.argmax(result.pressure), result.pressure.shape)
    assert abs(np.degrees(result.grid.theta[i]) - 90) < 10 and abs(np.degrees(result.grid.phi[j]) - 90) < 10


def test_floor_carries_load_only_where_the_film_would_fall_below_it() -> None:
    """The reported floor fraction is the load share of floor nodes, in [0, 1]."""
    result = _solve(65, True)
    assert 0.0 <= result.floor_fraction <= 1.0
    assert (result.n_floor_nodes > 0) == (result.floor_fraction > 0)


def test_without_floor_a_collapsing_film_raises_a_named_error() -> None:
    """On 33 nodes the branch ends in a fold near 12x speed (model.md 11 item 2): say so."""
    with pytest.raises(FilmCollapseError, match="reaches zero") as info:
        _solve(33, False)
    assert info.value.result is not None
    assert info.value.result.h_min_m < 1e-9


def test_newton_converges_superlinearly() -> None:
    """The last three Newton iterations each reduce the scaled residual by at least 10x.

    This is the solver's counterpart of a multigrid convergence factor: we guarantee a contraction
    factor <= 0.1 per iteration once the active set has settled (semismooth Newton, exact
    Jacobian by FFT inside GMRES); measured factors are 1e-2 to 1e-5.
    """
    history = _solve(65, True).history
    assert len(history) >= 4
    ratios = np.array(history[-3:]) / np.array(history[-4:-1])
    assert np.all(ratios <= 0.1)


def test_load_balance_in_three_directions_with_eccentricity_not_parallel_to_load() -> None:
    """A load with medial and posterior components is balanced componentwise (model.md section 4)."""
    params = get_preset("head36")
    params.numerics.grid = 33
    load = np.array([-400.0, 2500.0, 300.0])
    result = solve_steady(params, load=load, omega=np.array([1.5, 0.3, 0.2]))
    area = result.grid.node_area
    force = np.tensordot(result.grid.r_hat, result.pressure * area, axes=([1, 2], [0, 1]))
    assert np.linalg.norm(force - load) <= 1e-6 * np.linalg.norm(load)
    cosine = np.dot(result.eccentricity_m, load) / (
        np.linalg.norm(result.eccentricity_m) * np.linalg.norm(load)
    )
    assert cosine < 1.0 - 1e-9


def test_a_warm_start_that_meets_the_tolerances_is_the_solution_without_an_iteration() -> None:
    """Warm starts (the transient solver's use) reuse the previous state: a converged one is
    returned as it is (no Newton direction, no preconditioner); one with the pressures raised by
    1e-4 iterates again (3 iterations measured: the first is damped by the film trust region)."""
    params = get_preset("head28")
    params.numerics.grid = 33
    point = OperatingPoint(load=3000.0, omega=2.0)
    first = solve_steady(params, point)
    again = solve_steady(params, point, initial=first)
    assert again.converged and again.iterations == 0
    assert again.residual_reduction <= params.numerics.tolerance
    np.testing.assert_array_equal(again.pressure, first.pressure)
    assert again.h_central_m == pytest.approx(first.h_central_m, rel=1e-12)
    near = solve_steady(params, point, initial=replace(first, pressure=first.pressure * (1.0 + 1e-4)))
    assert near.converged and 1 <= near.iterations <= 4
    assert near.h_central_m == pytest.approx(first.h_central_m, rel=1e-6)


def _window_system(local, window, cavitated, cavitated_all, rng):
    """Return (jac, dense, full) of a Schur-preconditioner test: ``local`` (lil) with identity rows
    at the cavitated nodes, a random dense block of the non-cavitated window rows over the window
    columns, and the full matrix the two make."""
    import scipy.sparse as sp

    for node in cavitated_all:
        local[node, :] = 0.0
        local[node, node] = 1.0
    jac = sp.csr_matrix(local)
    dense = rng.random((int((~cavitated).sum()), window.size))
    full = jac.toarray()
    full[np.ix_(window[~cavitated], window)] += dense
    return jac, dense, full


def test_schur_preconditioner_solves_local_plus_window_matrix_exactly() -> None:
    """With exact borders the preconditioner inverts the local Jacobian plus the dense window block;
    cavitated rows (inside and outside the window) are identity rows, eliminated first, and their
    window columns' dense couplings still count."""
    import scipy.sparse as sp

    from hipwear.schur import SchurPreconditioner

    rng = np.random.default_rng(8)
    m = 60
    local = sp.random(m + 3, m + 3, density=0.08, random_state=9, format="lil")
    local.setdiag(10.0 + rng.random(m + 3))
    window = np.array([3, 7, 8, 15, 16, 22, 30, 41, 42, 50], dtype=np.int64)
    cavitated = np.zeros(window.size, dtype=bool)
    cavitated[[1, 5, 8]] = True
    outside = np.array([0, 11, 12, 33, 57], dtype=np.int64)  # cavitated nodes outside the window
    cavitated_all = np.sort(np.concatenate([window[cavitated], outside]))
    jac, dense, full = _window_system(local, window, cavitated, cavitated_all, rng)
    precond = SchurPreconditioner(jac, window, cavitated, dense, cavitated_all, m, exact_border=True)
    b = rng.random(m + 3)
    np.testing.assert_allclose(precond.solve(b), np.linalg.solve(full, b), rtol=1e-10, atol=1e-12)
    # the solver's layout: the dense columns split into the non-cavitated window nodes' block
    # (factorised in place) and the cavitated ones'
    split = (np.ascontiguousarray(dense[:, ~cavitated]), dense[:, cavitated])
    same = SchurPreconditioner(
        jac, window, cavitated, split, cavitated_all, m, exact_border=True, dense_split=True
    )
    np.testing.assert_allclose(same.solve(b), precond.solve(b), rtol=1e-12, atol=1e-14)
    assert np.shares_memory(same.lu_11[0], split[0])  # the window block factorised where it lies


@pytest.mark.parametrize("threads", ["1", "2"])
def test_without_exact_borders_the_preconditioner_inverts_the_matrix_less_its_border_couplings(
    monkeypatch: pytest.MonkeyPatch, threads: str
) -> None:
    """The solver's choice (``exact_border=False``): the window's LU (here, beside the far field's
    factorisation on the helper thread) and the 3x3 eccentricity complement give the exact
    inverse of the matrix whose far-field rows do not couple to the window's columns; the
    eccentricity columns keep their far-field couplings.  The far field factorised here (a small
    window) and on the helper, one thread and two: the same bits."""
    import scipy.sparse as sp

    import hipwear.schur as schur
    from hipwear.schur import SchurPreconditioner

    monkeypatch.setenv("HIPWEAR_THREADS", threads)
    monkeypatch.setattr(schur, "_FAR_ON_HELPER_ABOVE", 0)  # this small window's far field: helper
    rng = np.random.default_rng(12)
    m = 80
    local = sp.random(m + 3, m + 3, density=0.08, random_state=13, format="lil")
    local.setdiag(10.0 + rng.random(m + 3))
    for x in range(m, m + 3):  # the eccentricity columns reach the far field
        local[rng.choice(m, 12, replace=False), x] = rng.normal(size=12)
    window = np.array([5, 9, 10, 18, 26, 39, 45, 53, 60], dtype=np.int64)
    cavitated = np.zeros(window.size, dtype=bool)
    cavitated[[3, 7]] = True
    cavitated_all = np.sort(np.concatenate([window[cavitated], [1, 14, 70]]))
    jac, dense, full = _window_system(local, window, cavitated, cavitated_all, rng)
    far = np.setdiff1d(np.arange(m + 3), np.concatenate([window, cavitated_all, np.arange(m, m + 3)]))
    assert np.any(full[np.ix_(far, window[~cavitated])])  # there are border couplings to drop
    full[np.ix_(far, window[~cavitated])] = 0.0
    precond = SchurPreconditioner(jac, window, cavitated, dense, cavitated_all, m, exact_border=False)
    assert precond.nz_cols.size == 3
    b = rng.random(m + 3)
    np.testing.assert_allclose(precond.solve(b), np.linalg.solve(full, b), rtol=1e-10, atol=1e-12)
    monkeypatch.setenv("HIPWEAR_THREADS", "1" if threads == "2" else "2")
    monkeypatch.setattr(schur, "_FAR_ON_HELPER_ABOVE", 10**6)  # now here
    other = SchurPreconditioner(jac, window, cavitated, dense, cavitated_all, m, exact_border=False)
    np.testing.assert_array_equal(other.solve(b), precond.solve(b))


def test_the_far_field_cholesky_gives_the_same_exact_preconditioner() -> None:
    """With a far field of the Reynolds form (-diag(s) times a symmetric positive definite block),
    the Cholesky path of the preconditioner inverts the same matrix as the sparse LU path."""
    import scipy.sparse as sp

    from hipwear.schur import SchurPreconditioner

    rng = np.random.default_rng(10)
    m = 60
    local = sp.random(m + 3, m + 3, density=0.08, random_state=11, format="lil")
    local.setdiag(10.0 + rng.random(m + 3))
    window = np.array([4, 9, 10, 17, 25, 38, 44, 52], dtype=np.int64)
    cavitated = np.zeros(window.size, dtype=bool)
    cavitated[[2, 6]] = True
    cavitated_all = np.sort(np.concatenate([window[cavitated], [0, 13, 58]]))
    far = np.setdiff1d(np.arange(m), np.concatenate([window, cavitated_all]))
    g = rng.normal(size=(far.size, far.size)) * (rng.random((far.size, far.size)) < 0.1)
    spd = g @ g.T + np.eye(far.size)
    scale = np.ones(m + 3)
    scale[far] = rng.uniform(0.2, 1.0, far.size)
    block = -scale[far][:, None] * spd
    for a, row in enumerate(far):
        local[row, far] = block[a]
    jac, dense, full = _window_system(local, window, cavitated, cavitated_all, rng)
    rank = rng.permutation(m + 3)
    args = (jac, window, cavitated, dense, cavitated_all, m)
    with_chol = SchurPreconditioner(*args, exact_border=True, far_field=(scale, rank))
    with_lu = SchurPreconditioner(*args, exact_border=True)
    assert type(with_chol.lu_ff).__name__ == "ScaledSymmetricSolver"
    b = rng.random(m + 3)
    np.testing.assert_allclose(with_chol.solve(b), np.linalg.solve(full, b), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(with_chol.solve(b), with_lu.solve(b), rtol=1e-9, atol=1e-12)
    assert with_chol.nbytes > 0
    # many right-hand sides at once (the columns of a row update): each column as its own solve
    many = rng.random((m + 3, 5))
    for precond in (with_chol, with_lu):
        one_by_one = np.stack([precond.solve(many[:, q].copy()) for q in range(5)], axis=1)
        np.testing.assert_allclose(precond.solve_many(many), one_by_one, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(with_chol.solve_many(many), np.linalg.solve(full, many), rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="2-D right-hand side"):
        with_chol.solve_many(b)


def _coordinate_assembly(m, fluid_pos, rows, cols, vals, drdx, cav_pos, floor_pos, d00, floor_shape, lr):
    """The local Jacobian from coordinate triplets by scipy (what the CSR kernel replaces)."""
    import scipy.sparse as sp

    x_cols = np.arange(m, m + 3)
    r = [rows, np.repeat(fluid_pos, 3), cav_pos, floor_pos, np.repeat(floor_pos, 3), np.repeat(x_cols, m)]
    c = [cols, np.tile(x_cols, fluid_pos.size), cav_pos, floor_pos, np.tile(x_cols, floor_pos.size)]
    c.append(np.tile(np.arange(m), 3))
    v = [vals, drdx.ravel(), np.ones(cav_pos.size), np.full(floor_pos.size, d00), -floor_shape.ravel()]
    v.append(lr.ravel())
    out = sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(m + 3, m + 3))
    out.sum_duplicates()
    return out


def _assert_same_csr(a, b) -> None:
    np.testing.assert_array_equal(a.indptr, b.indptr)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.data, b.data)  # bit for bit: the same entries, the same order


def test_the_local_jacobian_is_assembled_as_scipy_assembles_its_triplets() -> None:
    """The compressed-row kernel gives scipy's CSR of the same triplets bit for bit (rows in any
    column order within a row, explicit zeros kept), on synthetic rows of every kind and on the
    linearisation of a converged 33-node solution with floor and cavitated nodes."""
    import scipy.sparse as sp

    from hipwear._kernels.assembly import local_jacobian_csr

    rng = np.random.default_rng(12)
    m = 40
    kinds = rng.integers(0, 3, m)
    fluid_pos, cav_pos, floor_pos = (np.flatnonzero(kinds == k) for k in (FLUID, CAVITATED, FLOOR))
    rows, cols = [], []
    for r in fluid_pos:  # up to 5 distinct columns per fluid row, shuffled
        picked = rng.permutation(m)[: rng.integers(1, 6)]
        rows += [r] * picked.size
        cols += list(picked)
    rows_a, cols_a = np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)
    vals = rng.normal(size=rows_a.size)
    vals[::7] = 0.0
    args = (
        m,
        fluid_pos,
        rows_a,
        cols_a,
        vals,
        rng.normal(size=(fluid_pos.size, 3)),
        cav_pos,
        floor_pos,
        0.37,
        rng.normal(size=(floor_pos.size, 3)),
        rng.normal(size=(3, m)),
    )
    indptr, indices, data = local_jacobian_csr(*args)
    assembled = sp.csr_matrix((data, indices, indptr), shape=(m + 3, m + 3))
    _assert_same_csr(assembled, _coordinate_assembly(*args))

    prob, solver, it = _prolonged(33)
    lin = solver.linearise(it)
    assert lin.floor_pos.size > 0 and lin.cav_pos.size > 0
    interior = prob.interior
    reference = _coordinate_assembly(
        interior.size,
        lin.fluid_pos,
        lin.rows_red,
        lin.cols_red,
        lin.vals,
        -(lin.d_h @ prob.rigid_shape),
        lin.cav_pos,
        lin.floor_pos,
        prob.d00,
        prob.rigid_shape[interior[lin.floor_pos]],
        lin.load_rows,
    )
    _assert_same_csr(lin.local_jacobian(), reference)


def test_the_jacobian_product_kernel_gives_the_numpy_products_bits() -> None:
    """J v by the fused kernel (session 19) equals, to the bit, the NumPy expression it replaced:
    the local triplets by np.add.at, the fluid rows' dr/dH by scipy's CSR product, cavitated rows
    copying v, floor rows the film change, the load rows (33 nodes, all three kinds present)."""
    prob, solver, it = _prolonged(33)
    lin = solver.linearise(it)
    assert lin.fluid_pos.size and lin.cav_pos.size and lin.floor_pos.size
    interior = prob.interior
    m = interior.size
    n = prob.grid.n
    for seed in range(3):
        v = np.random.default_rng(seed).normal(size=m + 3)
        dp_full = np.zeros(n * n)
        dp_full[interior] = v[:m]
        dh = prob.deformation(dp_full.reshape(n, n)).ravel() - prob.rigid_shape @ v[m:]
        gold = np.zeros(m + 3)
        np.add.at(gold, lin.rows_red, lin.vals * v[lin.cols_red])
        gold[lin.fluid_pos] += lin.d_h @ dh
        gold[lin.cav_pos] = v[lin.cav_pos]
        gold[lin.floor_pos] = dh[interior[lin.floor_pos]]
        gold[m:] = lin.load_rows @ v[:m]
        np.testing.assert_array_equal(solver._apply_jacobian(lin, v), gold)


def test_row_updates_give_the_rows_of_a_fresh_build_where_nodes_changed_kind(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The kept dense-window preconditioner with the rows of the nodes that changed kind replaced
    (``PreconditionerBuilder.row_updated``, Woodbury) is, row for row, the one built at the old iterate
    except at those nodes, and the one built at the new iterate there: 33 nodes, kind changes in
    the window (fluid -> floor) and outside it (cavitated <-> fluid)."""
    import hipwear.preconditioners as preconditioners
    from hipwear.ehl import _prolong
    from hipwear.newton import NewtonSolver, contact_window
    from hipwear.preconditioners import KeptPreconditioner
    from hipwear.steady_problem import row_scaling

    monkeypatch.setattr(preconditioners, "_ROW_UPDATE_MAX", 10**6)  # any number of changes
    result = _solve(33, True)
    params = get_preset("head28")
    params.numerics.grid = 33
    prob = SteadyProblem(params, np.array([0.0, 3000.0, 0.0]), np.array([2.0, 0.0, 0.0]))
    solver = NewtonSolver(prob)
    n = prob.grid.n

    def iterate(pressure: np.ndarray, ecc: np.ndarray):
        return solver.evaluate(pressure, ecc, row_scaling(prob, pressure, prob.film(pressure, ecc)))

    pressure, ecc = _prolong(result, prob)
    old = iterate(pressure, ecc)
    interior_mask = np.zeros((n, n), dtype=bool)
    interior_mask[1:-1, 1:-1] = True
    window = contact_window(prob, old, interior_mask)
    flat = pressure.ravel()
    outside = interior_mask.ravel().copy()
    outside[window] = False
    rng = np.random.default_rng(3)
    moved = 0.98 * flat  # fluid -> floor in the window
    moved[rng.choice(np.flatnonzero(outside & (flat > 0)), 4, replace=False)] = 0.0
    moved[rng.choice(np.flatnonzero(outside & (flat == 0)), 4, replace=False)] = 1e-3 * flat.max()
    new = iterate(moved.reshape(n, n), ecc)
    flips = np.flatnonzero(old.kind != new.kind)
    in_window = np.isin(flips, solver.idx_of[window])
    assert in_window.any() and (~in_window).any()
    assert set(new.kind[flips[in_window]]) == {FLOOR}
    assert set(old.kind[flips[~in_window]]) | set(new.kind[flips[~in_window]]) == {FLUID, CAVITATED}

    lin_old, lin_new = solver.linearise(old), solver.linearise(new)
    built_old = solver.builder.dense_window(lin_old, old.kind, window)
    built_new = solver.builder.dense_window(lin_new, new.kind, window)
    assert not built_old.single  # double precision: the matrices below are exact
    kept = KeptPreconditioner(built_old, window, old.kind.copy(), lin_old)
    updated = solver.builder.row_updated(kept, lin_new, flips, new.kind)
    assert updated is not None and updated.rank == flips.size

    size = prob.interior.size + 3

    def matrix(precond) -> np.ndarray:
        inverse = np.empty((size, size))
        unit = np.zeros(size)
        for j in range(size):
            unit[j] = 1.0
            inverse[:, j] = precond.solve(unit)
            unit[j] = 0.0
        return np.linalg.inv(inverse)

    m_old, m_new, m_upd = matrix(built_old), matrix(built_new), matrix(updated)
    others = np.setdiff1d(np.arange(size), flips)
    scale_new = np.abs(m_new[flips]).max(axis=1, keepdims=True)
    scale_old = np.abs(m_old[others]).max(axis=1, keepdims=True)
    assert np.max(np.abs(m_upd[flips] - m_new[flips]) / scale_new) < 1e-9
    assert np.max(np.abs(m_upd[others] - m_old[others]) / scale_old) < 1e-6
    assert np.max(np.abs(m_old[flips] - m_new[flips]) / scale_new) > 0.1  # the rows did change


def test_grid_sequencing_matches_a_cold_continuation_on_the_same_grid() -> None:
    """Above 65 nodes a cold start begins on the coarser grid; the answer must not depend on it."""
    params = get_preset("head28")
    params.numerics.grid = 129
    params.numerics.floor = True
    sequenced = solve_steady(params, OperatingPoint(load=3000.0, omega=2.0))
    prolonged = solve_steady(params, OperatingPoint(load=3000.0, omega=2.0), initial=sequenced)
    assert prolonged.h_central_m == pytest.approx(sequenced.h_central_m, rel=1e-6)
    assert sequenced.residual_reduction < 1e-6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"load": np.array([0.0, np.nan, 0.0]), "omega": np.array([2.0, 0.0, 0.0])}, "load"),
        ({"load": np.array([0.0, 0.0, 0.0]), "omega": np.array([2.0, 0.0, 0.0])}, "load"),
        ({"load": np.array([0.0, 3000.0, 0.0]), "omega": np.array([np.inf, 0.0, 0.0])}, "omega"),
    ],
)
def test_bad_vectors_raise_value_error_naming_the_parameter(kwargs: dict, message: str) -> None:
    """The Python API raises ValueError (InvalidParameterError) naming the parameter and unit."""
    params = get_preset("head28")
    params.numerics.grid = 33
    with pytest.raises(InvalidParameterError, match=message):
        SteadyProblem(params, kwargs["load"], kwargs["omega"])


def test_json_record_has_the_contract_keys() -> None:
    """The CLI's JSON keys are part of the contract (issue 2, item 6)."""
    record = _solve(33, True).to_json_dict()
    for key in (
        "h_min_nm",
        "h_central_nm",
        "p_max_MPa",
        "eccentricity_um",
        "load_error",
        "grid",
        "work_units",
    ):
        assert key in record
    assert len(record["eccentricity_um"]) == 3 and record["grid"] == 33 and record["seconds"] > 0


@pytest.mark.parametrize("kernel", ["halfspace", "layered"])
def test_semi_system_preconditioner_reaches_the_dense_window_solution(
    monkeypatch: pytest.MonkeyPatch, kernel: str
) -> None:
    """The two Newton preconditioners (dense window, semi-system) change the path, not the answer.

    Grids above 129 nodes use the semi-system (no dense block); forcing it at 65 nodes must give
    the dense-window solution to the solver tolerance.
    """
    import hipwear.newton as newton

    params = get_preset("head28")
    params.numerics.grid = 65
    params.numerics.kernel = kernel
    point = OperatingPoint(load=3000.0, omega=2.0)
    dense = solve_steady(params, point)
    monkeypatch.setattr(newton, "_DENSE_WINDOW_MAX", 0)
    semi = solve_steady(params, point)
    assert dense.converged and semi.converged
    assert semi.residual_reduction < 1e-6 and semi.load_error < 1e-4
    assert semi.h_central_m == pytest.approx(dense.h_central_m, rel=1e-5)
    assert semi.p_max_pa == pytest.approx(dense.p_max_pa, rel=1e-5)
    np.testing.assert_allclose(semi.eccentricity_m, dense.eccentricity_m, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("floor", [True, False])
def test_node_kinds_follow_the_argmin_rule(floor: bool) -> None:
    """The compiled node-kind rule equals min / argmin over (P, -sigma r, (H - h0)/D00), with
    np.argmin's ties (the earlier candidate) and NaN (the first NaN wins, phi NaN)."""
    params = get_preset("head28")
    params.numerics.grid = 33
    params.numerics.floor = floor
    prob = SteadyProblem(params, np.array([0.0, 3000.0, 0.0]), np.array([2.0, 0.0, 0.0]))
    rng = np.random.default_rng(7)
    n = prob.grid.n
    pressure = rng.choice([0.0, 0.5, 1.0, 2.0], size=(n, n))
    residual = rng.choice([-1.0, -0.5, 0.0, 0.5], size=(n, n))
    film = prob.h0 + prob.d00 * rng.choice([0.0, 0.5, 1.0, 3.0], size=(n, n))
    sigma = rng.choice([0.5, 1.0, 2.0], size=prob.interior.size)
    pressure.ravel()[prob.interior[:5]] = np.nan
    residual.ravel()[prob.interior[5:10]] = np.nan
    kind, phi = node_kinds(prob, pressure, film, residual, sigma)
    cands = [pressure.ravel()[prob.interior], -sigma * residual.ravel()[prob.interior]]
    if floor:
        cands.append((film.ravel()[prob.interior] - prob.h0) / prob.d00)
    stack = np.vstack(cands)
    kinds = np.array([CAVITATED, FLUID, FLOOR][: len(cands)])
    expected = kinds[np.argmin(stack, axis=0)]
    lowest = np.min(stack, axis=0)  # NaN where a candidate is NaN
    # the kernels compile with the safe fastmath flags (hipwear._jit), among them ``arcp``: the
    # division by the loop-invariant D00 may become a product with its reciprocal, 1 ulp off
    # NumPy's quotient on some CPUs (seen on AMD EPYC).  So phi is compared to 2 ulp, and where
    # two non-zero candidates lie within 4 ulp of each other (the test's constructed ties, such as
    # P = 0.5 against (H - h0)/D00 = 0.5) either of them is the argmin.  Everywhere else, exact
    # ties at zero included (np.argmin's rule: the earlier candidate), the kind is NumPy's.
    nan = np.isnan(lowest)
    np.testing.assert_array_equal(np.isnan(phi), nan)
    np.testing.assert_array_max_ulp(phi[~nan], lowest[~nan], maxulp=2)
    near = np.abs(stack - lowest) <= 4.0 * np.spacing(np.abs(lowest))  # tied with the minimum
    ambiguous = (near.sum(axis=0) > 1) & (lowest != 0.0)
    np.testing.assert_array_equal(kind[~ambiguous], expected[~ambiguous])
    candidate = np.argsort(kinds)[kind]  # which candidate each kernel kind stands for
    assert near[candidate[ambiguous], np.flatnonzero(ambiguous)].all()
    assert np.isnan(phi[:10]).all() and (kind[:5] == CAVITATED).all() and (kind[5:10] == FLUID).all()
    assert {FLUID, CAVITATED} <= set(kind.tolist()) and (FLOOR in kind) == floor


def test_the_gmres_forcing_term_follows_the_distance_to_the_convergence_test() -> None:
    """Far from the solution 1e-3; near it, half the ratio target/merit, capped at 0.1; a
    degenerate merit or target falls back to 1e-3."""
    from hipwear.newton import gmres_forcing

    target = 1e-6
    assert gmres_forcing(1.0, target) == 1e-3  # merit 1e6 x the target
    assert gmres_forcing(1e-4, target) == pytest.approx(5e-3)  # 100 x: 0.5 / 100
    assert gmres_forcing(2e-6, target) == pytest.approx(0.1)  # 2 x: 0.25, capped
    assert gmres_forcing(5e-7, target) == pytest.approx(0.1)  # already below the target
    assert gmres_forcing(0.0, target) == 1e-3 and gmres_forcing(1.0, 0.0) == 1e-3
    assert gmres_forcing(float("nan"), target) == 1e-3


@pytest.mark.parametrize(("n", "steps"), [(17, 1), (65, 2), (129, 4)])
def test_the_window_dilation_equals_scipys_binary_dilation(n: int, steps: int) -> None:
    from scipy.ndimage import binary_dilation

    from hipwear.newton import dilate

    rng = np.random.default_rng(n)
    mask = rng.random((n, n)) < 0.02
    mask[0, 3] = mask[n - 1, n - 1] = True  # on the edges
    assert np.array_equal(dilate(mask, steps), binary_dilation(mask, iterations=steps))


@pytest.mark.parametrize(("n", "margin"), [(65, 1), (129, 1), (257, 8)])
def test_the_contact_window_is_the_pressurised_core_dilated_by_the_grids_margin(n: int, margin: int) -> None:
    """Up to 129 nodes the dense window is the core (p above 3 % of p_max, or a film below 4 h_0)
    dilated by one node (session 25: faster wear updates than the former 2 at 65 and 4 at 129
    nodes); above, by n // 32 nodes as before.  A synthetic iterate: a pressurised disc, one thin
    node outside it, and the edges left out."""
    from types import SimpleNamespace

    from hipwear.newton import contact_window, dilate

    theta, phi = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    r2 = (theta - n // 2) ** 2 + (phi - n // 2) ** 2
    pressure = np.clip(1.0 - r2 / (n / 6) ** 2, 0.0, None)  # p > 3 % of p_max inside a disc
    film = np.full((n, n), 10.0)
    film[n // 2, 2] = 3.0  # below 4 h_0 = 4: part of the core though unpressurised
    prob = SimpleNamespace(grid=SimpleNamespace(n=n), floor=True, h0=1.0)
    it = SimpleNamespace(pressure=pressure, film=film)
    interior = np.zeros((n, n), dtype=bool)
    interior[1:-1, 1:-1] = True
    core = (pressure > 3e-2) | (film < 4.0)
    window = contact_window(prob, it, interior)  # type: ignore[arg-type]
    expected = np.flatnonzero((dilate(core, margin) & interior).ravel())
    assert np.array_equal(window, expected)
    assert not np.array_equal(window, np.flatnonzero((dilate(core, margin + 1) & interior).ravel()))


def test_a_newton_solver_and_its_preconditioner_are_freed_without_the_cyclic_collector() -> None:
    """The kept dense-window preconditioner holds the linearisation it was built from; nothing in
    that chain may point back at the solver.  A cycle there kept every time step's factorisations
    alive until Python's cyclic collector happened to run (session 17: a 257-node wear update
    peaked at 2.96 GB instead of 1.48 GB; docs/performance-log.md)."""
    import gc
    import weakref

    from hipwear.newton import NewtonSolver, damped_newton

    prob, _, start = _prolonged(33)
    pressure, ecc = start.pressure, start.ecc
    enabled = gc.isenabled()
    gc.disable()
    try:
        solver = NewtonSolver(prob)
        damped_newton(prob, 0.98 * pressure, ecc, tol=1e-8, load_tol=1e-4, max_iter=5, solver=solver)
        kept = solver._cache
        assert kept is not None and kept.lin is not None  # the chain under test was built
        refs = [weakref.ref(solver), weakref.ref(kept.precond), weakref.ref(kept.lin)]
        del solver, kept
        assert [ref() is None for ref in refs] == [True, True, True]
    finally:
        if enabled:
            gc.enable()


def test_the_single_precision_dense_block_preconditions_as_the_double_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A window whose Schur complement is factorised in single precision gets its dense elastic
    block in single precision too (kernel rounded to float32): the gathered influence block is
    the double one rounded, and the preconditioner's solves agree with an all-double build to
    float32 accuracy (65 nodes, the 3 kN contact: a window of several hundred nodes).  Measured:
    4.1-4.4e-5 relative, against 4.2-5.8e-5 for a double block in the single-precision complement
    (the code before session 17): the complement's float32 LU sets the level."""
    from hipwear.newton import contact_window
    from hipwear.schur import SchurPreconditioner

    prob, solver, it = _prolonged(65)
    n = prob.grid.n
    interior_mask = np.zeros((n, n), dtype=bool)
    interior_mask[1:-1, 1:-1] = True
    window = contact_window(prob, it, interior_mask)
    active = int(np.count_nonzero(it.kind[solver.idx_of[window]] != CAVITATED))
    assert SchurPreconditioner.factorised_in_single(active)

    builder = solver.builder
    block = builder.dense_elastic(window, window, single=True)
    assert block.dtype == np.float32
    np.testing.assert_array_equal(block, builder.dense_elastic(window, window).astype(np.float32))

    lin = solver.linearise(it)
    single = builder.dense_window(lin, it.kind, window)
    monkeypatch.setattr(SchurPreconditioner, "factorised_in_single", staticmethod(lambda unknowns: False))
    double = builder.dense_window(lin, it.kind, window)
    assert single.single and not double.single
    rng = np.random.default_rng(4)
    for _ in range(3):
        b = rng.standard_normal(prob.interior.size + 3)
        x_double = double.solve(b)
        rel = np.linalg.norm(single.solve(b) - x_double) / np.linalg.norm(x_double)
        assert rel < 1e-4


def test_a_stored_preconditioner_is_rebuilt_where_many_kinds_changed_else_gets_a_short_gmres_cycle(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A preconditioner stored by another operating point (as after a wear update, or a step of
    the previous cycle that has moved) is compared with the iterate first: where more nodes
    changed kind since its build than a row update of a stored one replaces
    (``_STORED_ROW_UPDATE_MAX``) it is rebuilt before GMRES starts; else those rows are replaced
    and it is tried for one GMRES cycle of ``_STALE_DENSE`` iterations, then rebuilt and stored
    if that fails (here with a cycle of 10, the budget of sessions 18-29: its other rows are the
    light load's); with the default cycle of 30 (session 30) it passes and is kept.  Either way
    the direction is the fresh build's to GMRES accuracy.  (Session 18 gave a stale one three
    cycles of 10; session 27 added the kind comparison: docs/performance-log.md.)"""
    from hipwear import newton
    from hipwear.ehl import _prolong
    from hipwear.newton import _STALE_DENSE, NewtonSolver, contact_window
    from hipwear.preconditioners import SolveMemory
    from hipwear.steady_problem import row_scaling

    prob, fresh_solver, it = _prolonged(33)
    mask = np.zeros(prob.grid.shape, dtype=bool)
    mask[1:-1, 1:-1] = True
    window = contact_window(prob, it, mask)
    sigma = row_scaling(prob, it.pressure, it.film)
    dp_fresh, dx_fresh = fresh_solver.newton_direction(it, window, rtol=1e-6, sigma=sigma)
    fresh = fresh_solver.gmres_iterations

    # a preconditioner of the light swing-phase load, stored under the step's key
    memory = SolveMemory()
    light = SteadyProblem(prob.params, np.array([0.0, 300.0, 0.0]), np.array([0.5, 0.0, 0.0]))
    light.memory, light.memory_key = memory, 7
    light_solver = NewtonSolver(light)
    p_light, x_light = _prolong(_solve(33, True), light)
    sigma_light = row_scaling(light, p_light, light.film(p_light, x_light))
    it_light = light_solver.evaluate(p_light, x_light, sigma_light)
    light_solver.newton_direction(it_light, window, rtol=1e-3, sigma=sigma_light)
    stale = memory.preconditioner(7)
    assert stale is not None and stale.kind is not None and stale.lin is not None
    # nodes whose kind changed since the light build (within the stored limit, as the short
    # GMRES cycle below shows: beyond it the preconditioner would be rebuilt at once)
    changed = int(np.count_nonzero(stale.kind != it.kind))

    def direction_from(stored: object) -> NewtonSolver:
        memory.store_preconditioner(7, stored)  # type: ignore[arg-type]
        prob.memory, prob.memory_key = memory, 7
        solver = NewtonSolver(prob)
        dp, dx = solver.newton_direction(it, window, rtol=1e-6, sigma=sigma)
        assert solver.rebuilds == 1, "the stale preconditioner was rebuilt"
        assert memory.preconditioner(7) is not stored, "and the fresh one stored"
        scale = float(np.abs(dp_fresh).max())
        np.testing.assert_allclose(dp, dp_fresh, atol=1e-5 * scale)
        np.testing.assert_allclose(dx, dx_fresh, atol=1e-5 * float(np.abs(dx_fresh).max()))
        return solver

    # the default cycle: its changed rows replaced, the stale preconditioner converges in it
    memory.store_preconditioner(7, stale)
    prob.memory, prob.memory_key = memory, 7
    kept = NewtonSolver(prob)
    dp, dx = kept.newton_direction(it, window, rtol=1e-6, sigma=sigma)
    assert kept.rebuilds == 0 and fresh < kept.gmres_iterations <= _STALE_DENSE[0] * _STALE_DENSE[1]
    # another preconditioner, another GMRES iterate of the same system (rtol 1e-6 on the
    # merit-scaled rows): the pressures agree as the rebuilt ones do, the eccentricity step (about
    # 1e-12 of the clearance, weighted by the three load rows only) to 1e-4 of itself (4e-5 seen)
    np.testing.assert_allclose(dp, dp_fresh, atol=1e-5 * float(np.abs(dp_fresh).max()))
    np.testing.assert_allclose(dx, dx_fresh, rtol=0, atol=1e-4 * float(np.abs(dx_fresh).max()))

    monkeypatch.setattr(newton, "_STALE_DENSE", (10, 1))  # a cycle it cannot pass
    short_cycle = 10 + fresh
    # its changed rows replaced, then one short GMRES cycle
    assert direction_from(stale).gmres_iterations == short_cycle
    # the same factorisation under the iterate's own kinds: nothing to replace, the same cycle
    assert direction_from(replace(stale, kind=it.kind.copy())).gmres_iterations == short_cycle
    # more changed nodes than a row update may replace: rebuilt at once
    monkeypatch.setattr(newton, "_STORED_ROW_UPDATE_MAX", changed - 1)
    assert direction_from(stale).gmres_iterations == fresh


def test_a_newton_direction_carries_its_film_change_and_line_search_films_follow_from_it() -> None:
    """The direction's film change comes from GMRES's vectors (no FFT of the direction) and
    equals the deformation of dP minus r_hat . dX; a line-search trial's film is the iterate's
    plus alpha times that change, with the projected nodes' deformation summed directly (a few
    nodes) or by FFT (many): each equals ``prob.film`` of the trial to rounding."""
    from hipwear.newton import _DIRECT_CLIP_MAX, contact_window, trial_film
    from hipwear.steady_problem import row_scaling

    prob, solver, it = _prolonged(33)
    n = prob.grid.n
    mask = np.zeros(prob.grid.shape, dtype=bool)
    mask[1:-1, 1:-1] = True
    window = contact_window(prob, it, mask)
    sigma = row_scaling(prob, it.pressure, it.film)
    dp, dx = solver.newton_direction(it, window, rtol=1e-6, sigma=sigma)
    assert solver.film_change is not None
    expected = prob.deformation(dp) - (prob.rigid_shape @ dx).reshape(n, n)
    scale = float(np.abs(expected).max())
    np.testing.assert_allclose(solver.film_change, expected, rtol=0, atol=1e-10 * scale)

    rng = np.random.default_rng(6)
    film_scale = float(np.abs(it.film).max())
    for clipped in (0, 5, 3 * _DIRECT_CLIP_MAX):  # none, the direct sum, the FFT
        step = rng.standard_normal((n, n)) * float(it.pressure.max()) * 0.05
        step[[0, -1], :] = 0.0
        step[:, [0, -1]] = 0.0
        raw = it.pressure + step
        positive = np.flatnonzero((raw[1:-1, 1:-1] > 0).ravel())
        raw[1:-1, 1:-1][raw[1:-1, 1:-1] < 0] = 0.0
        flat = raw[1:-1, 1:-1].reshape(-1)
        flat[rng.choice(positive, clipped, replace=False)] = -1e-3  # the projected nodes
        raw[1:-1, 1:-1] = flat.reshape(n - 2, n - 2)
        p_new = np.maximum(raw, 0.0)
        d_x = rng.standard_normal(3) * 1e-3
        change = prob.deformation(raw - it.pressure) - (prob.rigid_shape @ d_x).reshape(n, n)
        film = trial_film(prob, it.film, 1.0, change, raw, p_new, it.ecc + d_x)
        assert int(np.count_nonzero(raw < 0)) == clipped
        exact = prob.film(p_new, it.ecc + d_x)
        np.testing.assert_allclose(film, exact, rtol=0, atol=1e-12 * film_scale)


def test_the_hertzian_start_is_kept_per_load_and_equals_a_fresh_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """hertz_start_deformed keeps (pressure, deformation) per load vector, read-only, on grids up
    to HERTZ_CACHE_GRID_LIMIT: a second call returns the same arrays, bit for bit a fresh
    problem's, and the eccentricity still follows the wear gap (extra film) of the call."""
    from hipwear import steady_problem
    from hipwear.steady_problem import hertz_start_deformed

    params = get_preset("head28")
    params.numerics.grid = 33
    load, omega = np.array([0.0, 3000.0, 0.0]), np.array([2.0, 0.0, 0.0])
    prob = SteadyProblem(params, load, omega)
    p1, e1, d1 = hertz_start_deformed(prob, 1e-3)
    assert not p1.flags.writeable and not d1.flags.writeable
    prob.extra_film = np.full(prob.grid.shape, 2e-4)  # a uniform wear gap of 2e-4 clearances
    p2, e2, d2 = hertz_start_deformed(prob, 1e-3)
    assert p2 is p1 and d2 is d1
    fresh = SteadyProblem(params, load, omega)
    fresh.extra_film = prob.extra_film
    p3, e3, d3 = hertz_start_deformed(fresh, 1e-3)
    np.testing.assert_array_equal(p3, p1)
    np.testing.assert_array_equal(d3, d1)
    np.testing.assert_array_equal(e3, e2)
    assert float(np.linalg.norm(e2)) > float(np.linalg.norm(e1))  # the head sits deeper in the gap
    prob.set_operating_point(np.array([0.0, 1500.0, 0.0]), omega)
    assert hertz_start_deformed(prob, 1e-3)[0] is not p1  # another load: computed anew
    assert len(prob.hertz_cache) == 2
    monkeypatch.setattr(steady_problem, "HERTZ_CACHE_GRID_LIMIT", 17)
    above = SteadyProblem(params, load, omega)
    hertz_start_deformed(above, 1e-3)
    assert not above.hertz_cache  # grids above the limit keep nothing


def test_the_compiled_far_field_half_of_a_schur_solve_gives_the_numpy_path_bits() -> None:
    """SchurPreconditioner.solve with a Cholesky far field runs its far-field half in one compiled
    call (hipwear._kernels.schur_solve); the solve is bit for bit the NumPy and scipy path's."""
    from hipwear.cholesky import ScaledSymmetricSolver
    from hipwear.newton import contact_window

    prob, solver, it = _prolonged(33)
    mask = np.zeros(prob.grid.shape, dtype=bool)
    mask[1:-1, 1:-1] = True
    window = contact_window(prob, it, mask)
    precond = solver.builder.dense_window(solver.linearise(it), it.kind, window)
    chol = precond.lu_ff
    assert isinstance(chol, ScaledSymmetricSolver)

    class Generic:  # the same factor behind the generic interface: the NumPy path
        def solve(self, v: np.ndarray) -> np.ndarray:
            return chol.solve(v)

    rng = np.random.default_rng(9)
    for _ in range(3):
        b = rng.standard_normal(prob.interior.size + 3)
        fused = precond.solve(b)
        precond.lu_ff = Generic()
        try:
            generic = precond.solve(b)
        finally:
            precond.lu_ff = chol
        np.testing.assert_array_equal(fused, generic)
