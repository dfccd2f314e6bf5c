"""Discrete Reynolds operator (model.md 3.3, dimensionless form of section 5) against its NumPy twin,
finite differences, the vector form of (R2) and analytic wedge terms; grid node areas (model.md 10.6)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hipwear.grid import CupGrid
from hipwear.reynolds import ReynoldsOperator, surface_velocity
from tests.kernels.gold_reynolds import reynolds_residual_gold, reynolds_terms_gold, velocities_gold

INCLINATION = np.radians(35.0)
DT = 0.01
# wedge-face schemes of the operator, (second_order, limiter), and the twin's name for the limiter
SCHEMES = {"first": (False, False), "second": (True, False), "limited": (True, True)}
GOLD_LIMITER = {"first": None, "second": None, "limited": "minmod"}


def _operator(
    grid: CupGrid, omega: np.ndarray, scheme: str, time_step: float | None = None, wedge_factor: float = 1.0
) -> ReynoldsOperator:
    second_order, limiter = SCHEMES[scheme]
    return ReynoldsOperator(
        grid,
        omega,
        time_step=time_step,
        second_order=second_order,
        limiter=limiter,
        wedge_factor=wedge_factor,
    )


def _random_state(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random omega (3,), P >= 0 with P = 0 on the edges, H in [0.3, 1.7], H_old near H."""
    rng = np.random.default_rng(seed)
    omega = rng.uniform(-2.5, 2.5, 3)
    pressure = rng.uniform(0.0, 5.0, (n, n))
    pressure[0], pressure[-1], pressure[:, 0], pressure[:, -1] = 0.0, 0.0, 0.0, 0.0
    film = rng.uniform(0.3, 1.7, (n, n))
    film_old = film + 0.05 * rng.standard_normal((n, n))
    return omega, pressure, film, film_old


def _interior_rows(n: int) -> np.ndarray:
    i, j = np.meshgrid(np.arange(1, n - 1), np.arange(1, n - 1), indexing="ij")
    return (i * n + j).ravel()


# --------------------------------------------------------------------------- (a) kernel vs gold twin


@pytest.mark.parametrize(
    ("n", "scheme", "time_step", "wedge_factor"),
    list(itertools.product((17, 33), SCHEMES, (None, DT), (1.0, 0.37))),
)
def test_residual_matches_numpy_gold(
    n: int, scheme: str, time_step: float | None, wedge_factor: float
) -> None:
    """Kernel and twin agree to 1e-12 of the largest term: both are exact formulas, and the kernel's
    fastmath reassociation/contraction only reorders sums, costing a few ulp of the terms it adds.
    Random H has many local extrema, so every branch of the limiter is exercised."""
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, film_old = _random_state(n, seed=n + 7 * len(scheme))
    op = _operator(grid, omega, scheme, time_step, wedge_factor)
    if time_step is None:
        got = op.residual(pressure, film)
        ks, ho = 0.0, film
    else:
        got = op.residual(pressure, film, film_old)
        ks, ho = 12.0 / time_step, film_old
    args = (pressure, film, ho, grid.theta, grid.phi, omega, SCHEMES[scheme][0], 6.0 * wedge_factor, ks)
    terms = reynolds_terms_gold(*args, limiter=GOLD_LIMITER[scheme])
    gold = reynolds_residual_gold(*args, limiter=GOLD_LIMITER[scheme])
    scale = max(np.abs(t).max() for t in terms)
    assert scale > 0
    assert np.abs(got - gold).max() <= 1e-12 * scale
    edges = np.concatenate([got[0], got[-1], got[:, 0], got[:, -1]])
    assert np.all(edges == 0.0)


def test_residual_options_change_the_result() -> None:
    """Guard against a twin or kernel that ignores a switch: each option must change the residual."""
    grid = CupGrid(17, INCLINATION, 0.014)
    omega, pressure, film, film_old = _random_state(17, seed=3)
    res = {k: _operator(grid, omega, k).residual(pressure, film) for k in SCHEMES}
    squeezed = _operator(grid, omega, "second", time_step=DT).residual(pressure, film, film_old)
    size = np.abs(res["second"]).max()
    for a, b in itertools.combinations(SCHEMES, 2):
        assert np.abs(res[a] - res[b]).max() > 1e-3 * size
    assert np.abs(squeezed - res["second"]).max() > 1e-3 * size


# ------------------------------------------------------------------- (b) Jacobian vs finite differences


@pytest.mark.parametrize(("scheme", "time_step"), list(itertools.product(SCHEMES, (None, DT))))
def test_jacobian_matches_finite_differences(scheme: str, time_step: float | None) -> None:
    """dr/dP: r is linear in P, so a unit-step difference is exact up to round-off (1e-12 of max |J|).
    dr/dH: r is a cubic polynomial in H (piecewise, with the limiter), so a central difference with
    step d errs by d^2 r'''/6 plus round-off ~1e-16 max|r|/d; d = 1e-7 gives ~1e-9 of max |J| and
    makes crossing a limiter switch improbable; asserted at 1e-6 of max |J|."""
    n = 17
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, film_old = _random_state(n, seed=11)
    op = _operator(grid, omega, scheme, time_step)
    rows = _interior_rows(n)
    d_p, d_h = op.jacobian(pressure, film, rows)
    assert d_p.shape == (rows.size, n * n) and d_h.shape == (rows.size, n * n)

    def res(p: np.ndarray, h: np.ndarray) -> np.ndarray:
        return op.residual(p, h, film_old).ravel()[rows]

    fd_p = np.empty((rows.size, n * n))
    fd_h = np.empty((rows.size, n * n))
    step = 1e-7
    r0 = res(pressure, film)
    for k in range(n * n):
        e = np.zeros(n * n)
        e[k] = 1.0
        e = e.reshape(n, n)
        fd_p[:, k] = res(pressure + e, film) - r0
        fd_h[:, k] = (res(pressure, film + step * e) - res(pressure, film - step * e)) / (2 * step)
    jp, jh = d_p.toarray(), d_h.toarray()
    assert np.abs(jp - fd_p).max() <= 1e-12 * np.abs(jp).max()
    assert np.abs(jh - fd_h).max() <= 1e-6 * np.abs(jh).max()
    # sparsity as documented: 5 entries of dr/dP per row, at most 13 of dr/dH
    assert np.diff(d_p.indptr).max() <= 5 and np.diff(d_h.indptr).max() <= 13


@pytest.mark.parametrize(("scheme", "time_step"), list(itertools.product(SCHEMES, (None, DT))))
def test_dr_dp_is_minus_the_row_scale_times_a_symmetric_positive_definite_matrix(
    scheme: str, time_step: float | None
) -> None:
    """The far-field Cholesky of hipwear.ehl relies on it: over the interior nodes (boundary P = 0),
    dr/dP = -diag(poiseuille_row_scale[i]) C with C symmetric (to round-off) and positive definite."""
    n = 17
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=13)
    op = _operator(grid, omega, scheme, time_step)
    rows = _interior_rows(n)
    d_p, _ = op.jacobian(pressure, film, rows)
    a = d_p[:, rows].toarray()
    c = -a / op.poiseuille_row_scale[rows // n][:, None]
    assert np.abs(c - c.T).max() <= 1e-13 * np.abs(c).max()
    assert np.linalg.eigvalsh(0.5 * (c + c.T)).min() > 0.0


def test_jacobian_rows_follow_the_requested_order() -> None:
    """Row k of the returned matrices belongs to rows[k], for any order and subset of interior rows."""
    n = 33
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=5)
    op = _operator(grid, omega, "limited", time_step=DT)
    rows = _interior_rows(n)
    full_p, full_h = op.jacobian(pressure, film, rows)
    pick = np.random.default_rng(2).permutation(rows.size)[:200]
    sub_p, sub_h = op.jacobian(pressure, film, rows[pick])
    assert np.abs((sub_p - full_p[pick]).toarray()).max() == 0.0
    assert np.abs((sub_h - full_h[pick]).toarray()).max() == 0.0


@pytest.mark.parametrize("scheme", SCHEMES)
def test_jacobian_triplets_split_over_two_threads_equal_one_call(
    scheme: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """From ``_SPLIT_TRIPLETS_FROM`` rows the triplets are computed in two halves (two cores) and
    joined: the same triplets and compressed dr/dH, bit for bit, as one call over all rows."""
    import hipwear.reynolds as reynolds

    n = 33
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=7)
    op = _operator(grid, omega, scheme, time_step=DT)
    rows = _interior_rows(n)[::2]
    monkeypatch.setattr(reynolds, "_SPLIT_TRIPLETS_FROM", 10**9)
    (p_row, p_col, p_val), d_h = op.jacobian_parts(pressure, film, rows)
    monkeypatch.setattr(reynolds, "_SPLIT_TRIPLETS_FROM", 2)
    (s_row, s_col, s_val), s_h = op.jacobian_parts(pressure, film, rows)
    for one, split in ((p_row, s_row), (p_col, s_col), (p_val, s_val), (d_h.indptr, s_h.indptr)):
        np.testing.assert_array_equal(split, one)
    np.testing.assert_array_equal(s_h.indices, d_h.indices)
    np.testing.assert_array_equal(s_h.data, d_h.data)
    assert p_row.max() == rows.size - 1 and d_h.nnz > 5 * rows.size


@pytest.mark.parametrize("split", [False, True])
def test_reduced_triplets_and_film_jacobian_equal_their_numpy_construction(
    split: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``jacobian_reduced`` writes dr/dP in a reduced numbering and dr/dH in compressed rows in one
    compiled pass: entry for entry what the NumPy construction from the kernel's triplets (which
    the Newton linearisation used before) gives, in one part or two halves; the triplets' unused
    slots (the face writes' scratch included) keep row -1."""
    import hipwear._kernels.reynolds as kern
    import hipwear.reynolds as reynolds

    n = 33
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=11)
    op = _operator(grid, omega, "limited", time_step=DT)
    interior = _interior_rows(n)
    rng = np.random.default_rng(5)
    positions = np.sort(rng.choice(interior.size, size=interior.size // 2, replace=False))
    rows = interior[positions]
    to_red = -np.ones(n * n, dtype=np.int64)
    to_red[interior] = np.arange(interior.size)
    monkeypatch.setattr(reynolds, "_SPLIT_TRIPLETS_FROM", 2 if split else 10**9)
    # the halves (the second moved down after the first's entries) on any machine
    monkeypatch.setattr(reynolds, "thread_count", lambda: 2)
    (p_row, p_col, p_val), d_h = op.jacobian_parts(pressure, film, rows)
    (r_red, c_red, v_red), d_h2 = op.jacobian_reduced(pressure, film, rows, to_red, positions)
    cols = to_red[p_col]
    keep = cols >= 0
    assert not np.all(keep)  # rows next to the boundary have boundary columns
    np.testing.assert_array_equal(r_red, positions[p_row[keep]])
    np.testing.assert_array_equal(c_red, cols[keep])
    np.testing.assert_array_equal(v_red, p_val[keep])
    # dr/dH as compressed before: rows counted by bincount, the packed entries in kernel order
    pr, pc, pv, hr, hc, hv = kern.empty_triplets(rows.size)
    kern.jacobian_triplets(pressure, film, *op._coefficients(), rows, pr, pc, pv, hr, hc, hv)
    n_h = int(np.count_nonzero(hr >= 0))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(hr[:n_h], minlength=rows.size))])
    for mat in (d_h, d_h2):
        assert mat.shape == (rows.size, n * n) and mat.indices.dtype == np.int32
        np.testing.assert_array_equal(mat.indptr, indptr)
        np.testing.assert_array_equal(mat.indices, hc[:n_h])
        np.testing.assert_array_equal(mat.data, hv[:n_h])


@pytest.mark.parametrize(("scheme", "time_step"), list(itertools.product(SCHEMES, (None, DT))))
def test_jacobian_diagonal_matches_the_assembled_jacobian(scheme: str, time_step: float | None) -> None:
    """The row-scaling diagonal dr_ii/dP_ii + D00 dr_ii/dH_ii equals that of the assembled parts
    (the same terms summed in another order, with cancellation: round-off, 1e-12 of max |diagonal|)."""
    n = 33
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=7)
    op = _operator(grid, omega, scheme, time_step)
    rows = _interior_rows(n)
    d00 = 0.37
    d_p, d_h = op.jacobian(pressure, film, rows)
    k = np.arange(rows.size)
    ref = np.asarray(d_p[k, rows]).ravel() + np.asarray(d_h[k, rows]).ravel() * d00
    diag = op.jacobian_diagonal(pressure, film, rows, d00)
    assert np.max(np.abs(diag - ref)) <= 1e-12 * np.max(np.abs(ref))
    pick = rows[::7]
    np.testing.assert_array_equal(op.jacobian_diagonal(pressure, film, pick, d00), diag[::7])
    with pytest.raises(ValueError, match="interior"):
        op.jacobian_diagonal(pressure, film, np.array([0]), d00)


@pytest.mark.parametrize("row", [0, 5, 32, 33, 2 * 33 - 1, 33 * 33 - 1, -1, 33 * 33, 10**6])
def test_jacobian_kernels_refuse_rows_off_the_interior(row: int) -> None:
    """Edge nodes (first or last grid line either way) and indices off the grid are refused with
    a ValueError before the kernels read a row's neighbours; interior rows pass."""
    n = 33
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=8)
    op = _operator(grid, omega, "first", DT)
    rows = np.array([n + 1, row, 2 * n + 5])
    with pytest.raises(ValueError, match="interior"):
        op.jacobian_diagonal(pressure, film, rows, 0.37)
    with pytest.raises(ValueError, match="interior"):
        op.jacobian_parts(pressure, film, rows)
    inner = np.array([n + 1, 2 * n - 2, (n - 2) * n + n - 2])
    assert op.jacobian_diagonal(pressure, film, inner, 0.37).shape == (3,)


# --------------------------------------------------------------------------- (c) surface velocity (R2)


def test_surface_velocity_equals_vector_form() -> None:
    """(R2) against (omega x r_hat) . e_theta, e_phi: the same trigonometry summed in another order;
    |omega| <= 5.2 rad/s, so round-off is a few 1e-16; asserted at 1e-14."""
    rng = np.random.default_rng(4)
    theta = rng.uniform(0.0, np.pi, 40)[:, None]
    phi = rng.uniform(-np.pi, 2 * np.pi, 50)[None, :]
    for omega in rng.uniform(-3.0, 3.0, (20, 3)):
        u_th, u_ph = surface_velocity(theta, phi, omega)
        v_th, v_ph = velocities_gold(theta, phi, omega)
        assert u_th.shape == u_ph.shape == (40, 50)
        assert np.abs(u_th - v_th).max() <= 1e-14
        assert np.abs(u_ph - v_ph).max() <= 1e-14


@pytest.mark.parametrize("n", [33, 65])
def test_operator_face_velocities_equal_surface_velocity_at_the_faces(n: int) -> None:
    """The operator's wedge velocities (computed by component) equal surface_velocity at the theta
    faces (times sin theta_f) and the phi faces bit for bit, signs of zero included."""
    grid = CupGrid(n, np.radians(45.0), 0.014)
    theta_f = grid.theta[:-1] + 0.5 * grid.dtheta
    phi_f = grid.phi[:-1] + 0.5 * grid.dphi
    rng = np.random.default_rng(n)
    for omega in [np.zeros(3), np.array([2.0, 0.0, 0.0]), *rng.uniform(-3.0, 3.0, (6, 3))]:
        op = ReynoldsOperator(grid, omega, 0.01)
        u_th, _ = surface_velocity(theta_f[:, None], grid.phi[None, :], omega)
        _, u_ph = surface_velocity(grid.theta[:, None], phi_f[None, :], omega)
        ft = np.sin(theta_f)[:, None] * u_th
        assert op._ft.shape == ft.shape and op._gp.shape == u_ph.shape
        assert np.array_equal(op._ft, ft) and np.array_equal(op._gp, u_ph)
        assert np.array_equal(np.signbit(op._ft), np.signbit(ft))
        assert op._ft.flags.c_contiguous and op._gp.flags.c_contiguous


def test_surface_velocity_sanity_of_model_md_3_1() -> None:
    """FE alone: U = -R omega_x e_theta at the superior point; IE alone: no sliding there (spin)."""
    th, ph = np.array([np.pi / 2]), np.array([np.pi / 2])
    u_th, u_ph = surface_velocity(th, ph, np.array([2.0, 0.0, 0.0]))
    assert u_th[0] == pytest.approx(-2.0, abs=1e-15) and u_ph[0] == pytest.approx(0.0, abs=1e-15)
    u_th, u_ph = surface_velocity(th, ph, np.array([0.0, 1.3, 0.0]))
    assert abs(u_th[0]) <= 1e-15 and abs(u_ph[0]) <= 1e-15


# ------------------------------------------------------------------- (d) rigid rotation is divergence-free


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("n", [17, 65])
def test_constant_film_gives_zero_wedge(n: int, scheme: str) -> None:
    """H = const, P = 0: the discrete wedge vanishes to round-off, not just to O(dtheta^2).

    With H constant the face fluxes are H sin(th_{i+1/2}) u_th(ph_j) and H u_ph(th_i, ph_{j+1/2})
    (second-order faces 1.5 H - 0.5 H = H; limited: minmod(0, 0) = 0). Exactly,
    sin(th_{i+1/2}) - sin(th_{i-1/2}) = 2 sin(dth/2) cos(th_i) and
    u_ph(th_i, ph_{j+1/2}) - u_ph(th_i, ph_{j-1/2}) = -2 sin(dph/2) cos(th_i) u_th(ph_j),
    so C_ij = 6 H sin(th_i) cos(th_i) u_th(ph_j) [sin(dth/2)/(dth/2) - sin(dph/2)/(dph/2)], which is
    identically 0 because CupGrid has dth = dph.  Tolerance: 1e-13 of the size of one face-flux
    difference, 6 H max|u| / dth (the cancellation leaves a few ulp of it)."""
    grid = CupGrid(n, INCLINATION, 0.014)
    assert grid.dtheta == grid.dphi
    rng = np.random.default_rng(n)
    h0 = 0.8
    for omega in rng.uniform(-2.5, 2.5, (5, 3)):
        op = _operator(grid, omega, scheme)
        r = op.residual(np.zeros(grid.shape), np.full(grid.shape, h0))
        scale = 6.0 * h0 * 2.0 * np.abs(omega).sum() / grid.dtheta
        assert np.abs(r).max() <= 1e-13 * scale


def test_constant_film_wedge_with_unequal_spacing_is_second_order() -> None:
    """On a grid with dth != dph (the twin accepts one; CupGrid does not make one) the same identity
    leaves the exact remainder 6 H sin cos u_th [sinc(dth/2) - sinc(dph/2)] = O(dth^2 - dph^2): the
    exact cancellation of the test above is a property of CupGrid's equal spacing."""
    theta = np.linspace(0.0, np.pi, 33)
    phi = INCLINATION + np.linspace(0.0, np.pi, 49)
    omega = np.array([1.1, -0.7, 0.4])
    h0 = 0.8
    film = np.full((theta.size, phi.size), h0)
    _, wedge, _ = reynolds_terms_gold(np.zeros_like(film), film, film, theta, phi, omega, True)
    dth, dph = theta[1] - theta[0], phi[1] - phi[0]
    u_th, _ = velocities_gold(theta[:, None], phi[None, :], omega)
    predicted = 6.0 * h0 * np.sin(theta)[:, None] * np.cos(theta)[:, None] * u_th
    predicted *= np.sin(dth / 2) / (dth / 2) - np.sin(dph / 2) / (dph / 2)
    predicted[0], predicted[-1], predicted[:, 0], predicted[:, -1] = 0.0, 0.0, 0.0, 0.0
    assert np.abs(predicted).max() > 1e-4
    assert np.abs(wedge - predicted).max() <= 1e-12 * 6.0 * h0 * 2.0 / dth


# --------------------------------------------------------------------------- (e) wedge order of accuracy


def _wedge_errors(n: int, scheme: str) -> tuple[float, float]:
    """(max, mean) relative error of C_ij for H = 1 - 0.5 a . r_hat, omega = (1, 0, 0), beta = 45 deg,
    over the band 28.125-151.875 deg (5/32 pi to 27/32 pi: nodes of every grid 33, 65, 129) in theta
    and in phi - beta, relative to max |C|.  Exact: the rotation is divergence-free,
    dH/dth = -a.e_th/2 and dH/dph = -sin(th) a.e_ph/2, so
    C = 6 sin(th)[sin(th) u_th H_th + u_ph H_ph] = -3 sin^2(th) a.(omega x r_hat).  The band contains
    the upwind switches u_th = 0 (phi = 180 deg), u_ph = 0 (theta = 90, phi = 90 deg) and lines where
    dH/dth = 0 or dH/dph = 0 (extrema of H along a grid line, where the limiter drops to first order)."""
    grid = CupGrid(n, np.radians(45.0), 0.014)
    a = np.array([0.3, 0.8, 0.52])
    a /= np.linalg.norm(a)
    omega = np.array([1.0, 0.0, 0.0])
    film = 1.0 - 0.5 * np.tensordot(a, grid.r_hat, axes=1)
    wedge = -_operator(grid, omega, scheme).residual(np.zeros(grid.shape), film)
    sliding = np.cross(omega, np.moveaxis(grid.r_hat, 0, -1))
    exact = -3.0 * grid.sin_theta[:, None] ** 2 * (sliding @ a)
    k0, k1 = 5 * (n - 1) // 32, 27 * (n - 1) // 32
    band = (slice(k0, k1 + 1), slice(k0, k1 + 1))
    err = np.abs(wedge[band] - exact[band]) / np.abs(exact[band]).max()
    return float(err.max()), float(err.mean())


# scheme -> (band for the max-norm order, band for the mean-norm order), between 65 and 129 nodes
ORDER_BANDS = {
    "first": ((0.85, 1.15), (0.85, 1.15)),
    "second": ((1.8, 2.2), (1.8, 2.2)),
    "limited": ((0.85, 1.15), (1.8, 2.2)),
}


@pytest.mark.parametrize("scheme", SCHEMES)
def test_wedge_observed_order(scheme: str) -> None:
    """Observed order of the wedge term, grids 33/65/129, max and mean norms over the band.

    Measured (max norm, 33/65/129): first 7.2 / 3.6 / 1.8 %, order 0.99; second 0.20 / 0.049 /
    0.012 %, order 2.03; limited 4.3 / 2.3 / 1.2 %, order 0.9 in the max norm but 1.95 in the mean
    norm: minmod clips the slope to 0 (first order) on the lines where H has an extremum along a
    grid direction, an O(h) error on a set of measure O(h).  Bands: 0.85-1.15 and 1.8-2.2 between 65
    and 129, 0.3 wider between 33 and 65 (pre-asymptotic).  Levels at 129: model.md 3.3 quotes a
    2.5 % first-order wedge error in a smooth test; asserted first < 3 %, second < 0.05 %,
    limited < 2 %."""
    errs = np.array([_wedge_errors(n, scheme) for n in (33, 65, 129)])
    orders = np.log2(errs[:-1] / errs[1:])  # rows: 33->65, 65->129; columns: max, mean
    for col, (lo, hi) in enumerate(ORDER_BANDS[scheme]):
        assert lo <= orders[1, col] <= hi, (errs, orders)
        assert lo - 0.3 <= orders[0, col] <= hi + 0.3, (errs, orders)
    assert errs[2, 0] < {"first": 0.03, "second": 5e-4, "limited": 0.02}[scheme], errs


# --------------------------------------------------------------------------- (f) node areas (model.md 10.6)


@pytest.mark.parametrize("n", [33, 65, 129])
def test_node_area_sum(n: int) -> None:
    """Trapezoid weights sum to 2 pi within 0.1 % (exactly pi (pi/N) cot(pi/2N): -0.080 % at N = 32);
    the plain sum (full weight on the phi-edge nodes) is exactly (N+1)/N times larger (round-off)."""
    grid = CupGrid(n, INCLINATION, 0.014)
    intervals = n - 1
    total = grid.weights.sum()
    assert abs(total / (2 * np.pi) - 1.0) <= 1e-3
    exact = np.pi * (np.pi / intervals) / np.tan(np.pi / (2 * intervals))
    assert total == pytest.approx(exact, rel=1e-13)
    plain = (grid.sin_theta[:, None] * grid.dtheta * grid.dphi * np.ones(grid.shape)).sum()
    assert plain / total == pytest.approx((intervals + 1) / intervals, rel=1e-13)
    assert np.allclose(grid.node_area, grid.weights * grid.radius**2, rtol=1e-15, atol=0)


@pytest.mark.parametrize("scheme", ["first", "limited"])
def test_eccentricity_columns_equal_scipy_product_bit_for_bit(scheme: str) -> None:
    """The Newton linearisation's dr/dX = -(dr/dH) r_hat from the compressed rows in one compiled
    pass: the bits of scipy's CSR times dense product, negated."""
    from hipwear._kernels.assembly import eccentricity_columns

    n = 33
    grid = CupGrid(n, INCLINATION, 0.014)
    omega, pressure, film, _ = _random_state(n, seed=3)
    op = _operator(grid, omega, scheme, time_step=DT)
    rows = _interior_rows(n)
    _, d_h = op.jacobian_parts(pressure, film, rows)
    shape = np.ascontiguousarray(grid.r_hat.reshape(3, -1).T)
    out = np.empty((rows.size, 3))
    eccentricity_columns(d_h.indptr, d_h.indices, d_h.data, shape, out)
    assert d_h.nnz > 5 * rows.size
    assert np.array_equal(out, -(d_h @ shape))
