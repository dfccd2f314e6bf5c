"""Elastic layer: Legendre compliances (model.md 6.2), ESDC cell kernel and FFT (6.1, 6.3), checks 6.5."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import eval_legendre

from hipwear._kernels.elastic import add_point_deformations, gather_influence
from hipwear._kernels.legendre import legendre_series, legendre_table
from hipwear.elasticity import (
    ElasticKernel,
    cap_cell_kernel,
    cell_kernel_degrees,
    combined_compliance,
    lanczos_factors,
    legendre_compliance,
)
from hipwear.errors import InvalidParameterError
from hipwear.grid import CupGrid
from hipwear.params import Geometry, Material
from hipwear.presets import head28, head36
from tests.kernels.gold_elastic import gather_influence_gold
from tests.kernels.gold_legendre import legendre_series_gold, legendre_table_gold

H28 = head28()
H36 = head36()
RIGID28 = Geometry(head_diameter=28.0, diametral_clearance=40.0, support_thickness=0.0)
MAT = Material()

# model.md 6.2: G_n / G_n^B (same body, same radius), 4 significant digits
TABLE_N = (0, 2, 3, 5, 10, 50, 400)
TABLE = {
    "cup 28 layered": (H28.geometry, "cup", (0.2418, 1.9295, 1.5830, 1.1288, 0.9918, 0.9978, 0.9997)),
    "cup 36 layered": (H36.geometry, "cup", (0.2656, 2.2355, 1.9608, 1.3062, 1.0023, 0.9978, 0.9997)),
    "head": (H28.geometry, "head", (0.1099, 1.2185, 1.0844, 1.0337, 1.0131, 1.0023, 1.0003)),
    "cup 28 rigid back": (RIGID28, "cup", (0.1047, 0.5143, 0.6860, 0.8947, 0.9876, 0.9978, 0.9997)),
}


def _ratio(geometry: Geometry, body: str, n_max: int) -> np.ndarray:
    g = legendre_compliance(n_max, geometry, MAT, body)
    gb = legendre_compliance(n_max, geometry, MAT, f"{body}_halfspace")
    gb[1] = 1.0  # G_1 := 0 for both; the ratio at n = 1 is not used
    return g / gb


# --------------------------------------------------------------------------- kernels vs NumPy gold


def test_legendre_kernels_match_gold_and_scipy() -> None:
    """Numba recurrence equals its NumPy twin to 1e-12 (same recurrence; only fastmath reassociation
    differs) and scipy's eval_legendre to 1e-12 absolute for n <= 200 (|P_n| <= 1)."""
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(-1, 1, 600), [1.0, -1.0, 0.0, 1.0 - 1e-9]])
    table = np.empty((x.size, 201))
    legendre_table(x, table)
    np.testing.assert_allclose(table, legendre_table_gold(x, 200), rtol=0, atol=1e-12)
    np.testing.assert_allclose(table, eval_legendre(np.arange(201)[None, :], x[:, None]), rtol=0, atol=1e-12)
    c = rng.standard_normal(3000) / np.arange(1, 3001)
    out = np.empty(x.size)
    legendre_series(x, c, out)
    gold = legendre_series_gold(x, c)
    assert np.max(np.abs(out - gold)) <= 1e-12 * np.max(np.abs(gold))


# --------------------------------------------------------------------------- compliances


@pytest.mark.parametrize("case", list(TABLE))
def test_compliance_ratio_table(case: str) -> None:
    """G_n/G_n^B against the table of model.md 6.2.  Acceptance is 1 %; we assert 0.1 %, which
    still covers the rounding of the 4-digit entries (<= 5e-5 absolute on values >= 0.1)."""
    geometry, body, ref = TABLE[case]
    ratio = _ratio(geometry, body, 400)
    np.testing.assert_allclose(ratio[list(TABLE_N)], ref, rtol=1e-3)


def test_absolute_cup_compliances() -> None:
    """G_0^cup and G_2^cup (m/Pa) of model.md 6.2, given to 4 digits: 0.1 % (rounding is <= 0.01 %)."""
    g28 = legendre_compliance(2, H28.geometry, MAT, "cup")
    g36 = legendre_compliance(2, H36.geometry, MAT, "cup")
    np.testing.assert_allclose([g28[0], g36[0]], [5.875e-14, 8.299e-14], rtol=1e-3)
    np.testing.assert_allclose([g28[2], g36[2]], [9.378e-14, 1.397e-13], rtol=1e-3)


@pytest.mark.parametrize("body", ["cup", "head"])
def test_halfspace_limit_and_stability(body: str) -> None:
    """Check 6.5.1: G_n/G_n^B -> 1 within 0.3 % at n = 400; up to n = 2e4 the ratio stays finite,
    within 1e-3 of 1 (it is 1 -+ 0.11/n), and smooth (second differences < 1e-8: no round-off blow-up
    of the 8x8 systems, which the scaled radii r*_m prevent)."""
    ratio = _ratio(H28.geometry, body, 20000)
    assert abs(ratio[400] - 1.0) < 3e-3
    tail = ratio[400:]
    assert np.all(np.isfinite(tail))
    assert np.max(np.abs(tail - 1.0)) < 1e-3
    assert np.max(np.abs(np.diff(tail, 2))) < 1e-8
    assert abs(ratio[20000] - 1.0) < 1e-5


def _lame_shell(a: float, b: float, e: float, nu: float, p_in: float, p_out: float, r: float) -> float:
    """Radial displacement (m) of a thick spherical shell a < r < b under inner/outer pressures (Pa)
    (Lame; Timoshenko & Goodier, Theory of Elasticity, section 137)."""
    d = b**3 - a**3
    return (p_in * a**3 - p_out * b**3) / d * (1 - 2 * nu) * r / e + (p_in - p_out) * a**3 * b**3 / d * (
        1 + nu
    ) / (2 * e * r**2)


@pytest.mark.parametrize("geometry", [H28.geometry, H36.geometry, RIGID28], ids=["28", "36", "28 rigid"])
def test_n0_against_composite_lame(geometry: Geometry) -> None:
    """Check 6.5.2: G_0^cup equals the closed-form composite Lame solution (wall under unit inner
    pressure and interface pressure q; support layer between q and a rigid outer radius), to 1e-10
    (both are exact; the difference is round-off of 2x2 / 4x4 solves)."""
    a, b, c = geometry.cup_radius_m, geometry.cup_outer_radius_m, geometry.support_outer_radius_m
    e1, nu1 = MAT.cup_modulus * 1e9, MAT.cup_poisson
    e2, nu2 = MAT.support_modulus * 1e9, MAT.support_poisson

    def wall_b(q: float) -> float:
        return _lame_shell(a, b, e1, nu1, 1.0, q, b)

    if geometry.support_thickness == 0.0:
        # u(b) = 0: linear in q
        q = -wall_b(0.0) / (wall_b(1.0) - wall_b(0.0))
    else:
        # support: u(c) = 0 fixes its outer pressure p2 (linear), then u(b) = k q
        def support(q: float, p2: float, r: float) -> float:
            return _lame_shell(b, c, e2, nu2, q, p2, r)

        p2 = -support(1.0, 0.0, c) / (support(1.0, 1.0, c) - support(1.0, 0.0, c))
        k = support(1.0, p2, b)
        q = wall_b(0.0) / (k - (wall_b(1.0) - wall_b(0.0)))
    g0 = _lame_shell(a, b, e1, nu1, 1.0, q, a)
    assert legendre_compliance(0, geometry, MAT, "cup")[0] == pytest.approx(g0, rel=1e-10)
    head = legendre_compliance(0, geometry, MAT, "head")[0]
    assert head == pytest.approx(geometry.head_radius_m * (1 - 2 * 0.3) / 210e9, rel=1e-14)


def test_homogeneous_support_equals_thick_wall() -> None:
    """The 8x8 interface conditions: a support layer with the wall's own constants is the same body
    as one wall of the summed thickness on the rigid backing, for every n (1e-8 relative)."""
    same = Material(support_modulus=MAT.cup_modulus, support_poisson=MAT.cup_poisson)
    layered = Geometry(
        head_diameter=28.0, diametral_clearance=40.0, cup_wall_thickness=5.0, support_thickness=4.0
    )
    single = Geometry(
        head_diameter=28.0, diametral_clearance=40.0, cup_wall_thickness=9.0, support_thickness=0.0
    )
    g_two = legendre_compliance(3000, layered, same, "cup")
    g_one = legendre_compliance(3000, single, same, "cup")
    np.testing.assert_allclose(g_two, g_one, rtol=1e-8, atol=0)


def test_conventions() -> None:
    """G_1 := 0 for every body and kind; the half-space formulas are exact; layered = cup + head."""
    n = np.arange(51.0)
    g = H28.geometry
    for body in ("cup", "head", "cup_halfspace", "head_halfspace"):
        assert legendre_compliance(50, g, MAT, body)[1] == 0.0
    hs = combined_compliance(50, g, MAT, "halfspace")
    ref = 8 * g.head_radius_m / (MAT.equivalent_modulus_pa * (2 * n + 1))
    assert hs[1] == 0.0
    np.testing.assert_allclose(np.delete(hs, 1), np.delete(ref, 1), rtol=1e-15)
    cup_b = legendre_compliance(50, g, MAT, "cup_halfspace")
    np.testing.assert_allclose(cup_b[2:], 2 * 0.91 * g.cup_radius_m / (210e9 * (n[2:] + 0.5)), rtol=1e-15)
    lay = combined_compliance(50, g, MAT, "layered")
    np.testing.assert_allclose(
        lay, legendre_compliance(50, g, MAT, "cup") + legendre_compliance(50, g, MAT, "head"), rtol=1e-15
    )
    assert np.all(np.delete(lay, 1) > 0)


def test_invalid_inputs() -> None:
    """Bad body/kind/degree raise InvalidParameterError naming the parameter."""
    with pytest.raises(InvalidParameterError, match="body"):
        legendre_compliance(10, H28.geometry, MAT, "femur")
    with pytest.raises(InvalidParameterError, match="kind"):
        combined_compliance(10, H28.geometry, MAT, "rigid")
    with pytest.raises(InvalidParameterError, match="n_max"):
        legendre_compliance(-1, H28.geometry, MAT, "cup")
    with pytest.raises(InvalidParameterError, match="kind"):
        ElasticKernel.build(CupGrid(17), H28.geometry, MAT, "plane")


# --------------------------------------------------------------------------- cell kernel


def _love(x: float, y: float, half_a: float, half_b: float, e_star: float) -> float:
    """Love's exact rectangle (Johnson 1985, model.md 6.3), both bodies: E' (m per Pa)."""

    def t(xx: float, yy: float) -> float:
        rr = math.hypot(xx, yy)
        return (xx * math.log(yy + rr) if xx != 0 else 0.0) + (yy * math.log(xx + rr) if yy != 0 else 0.0)

    s = (
        t(x + half_a, y + half_b)
        - t(x + half_a, y - half_b)
        - t(x - half_a, y + half_b)
        + t(x - half_a, y - half_b)
    )
    return 2.0 / (math.pi * e_star) * s


def _full_halfspace_kernel(grid: CupGrid) -> np.ndarray:
    """Cap-cell kernel with the complete Boussinesq content (G_1^B kept), as in the check of 6.3."""
    n_deg = cell_kernel_degrees(grid)
    g = 8 * grid.radius / (MAT.equivalent_modulus_pa * (2 * np.arange(n_deg + 1) + 1.0))
    return cap_cell_kernel(grid, g)


@pytest.mark.parametrize("n", [129, 257])
def test_halfspace_cell_kernel_against_love(n: int) -> None:
    """Check 6.5.3: the half-space cap-cell kernel against Love's rectangle within 1 % at the self cell
    and near neighbours (spec: self +0.5 %, first neighbours <= 0.8 %; the cap is a circle of the cell's
    area).  Far out the difference must be the sphere's chord effect: at 45 deg the ratio is
    arc/chord = (pi/4)/(2 sin(pi/8)) within 0.05 %."""
    r = H28.geometry.head_radius_m
    grid = CupGrid(n, 0.0, r)
    d = _full_halfspace_kernel(grid)
    a = r * grid.dtheta / 2
    for i, j in [(0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (2, 1), (3, 3), (5, 0)]:
        love = _love(2 * i * a, 2 * j * a, a, a, MAT.equivalent_modulus_pa)
        assert d[n - 1 + i, n - 1 + j] == pytest.approx(love, rel=1e-2), (i, j)
    assert d[n - 1, n - 1] / _love(0, 0, a, a, MAT.equivalent_modulus_pa) - 1 == pytest.approx(
        0.005, abs=1e-3
    )
    quarter = (n - 1) // 4
    far = d[n - 1 + quarter, n - 1] / _love(2 * quarter * a, 0, a, a, MAT.equivalent_modulus_pa)
    assert far == pytest.approx((math.pi / 4) / (2 * math.sin(math.pi / 8)), rel=5e-4)


def test_kernel_matches_spec_sum_and_g1_convention() -> None:
    """ElasticKernel("halfspace") is the 6.3 sum with G_1 := 0: it differs from the full-Boussinesq
    kernel by exactly s_1 G_1^B q_1 cos(gamma) (to 1e-12 of D_00), Nmax = ceil(60/rho) (8666 at 257),
    and it is symmetric in +-i', +-j' and i' <-> j'."""
    grid = CupGrid(33, 0.0, H28.geometry.head_radius_m)
    k = ElasticKernel.build(grid, H28.geometry, MAT, "halfspace")
    full = _full_halfspace_kernel(grid)
    n_deg = cell_kernel_degrees(grid)
    assert k.n_degrees == n_deg
    omc = grid.dtheta * grid.dphi / (2 * math.pi)
    q1 = 0.5 * (1.0 - eval_legendre(2, 1.0 - omc))
    g1 = 8 * grid.radius / (3 * MAT.equivalent_modulus_pa)
    off = np.arange(-32, 33) * grid.dtheta
    cos_g = np.cos(off)[:, None] * np.cos(off)[None, :]
    expected = full - lanczos_factors(n_deg)[1] * g1 * q1 * cos_g
    np.testing.assert_allclose(k.influence, expected, rtol=0, atol=1e-12 * k.self_compliance)
    assert k.self_compliance == k.influence[32, 32]
    np.testing.assert_array_equal(k.influence, k.influence[::-1, :])
    np.testing.assert_array_equal(k.influence, k.influence[:, ::-1])
    np.testing.assert_array_equal(k.influence, k.influence.T)
    assert cell_kernel_degrees(CupGrid(257)) == 8666


@pytest.mark.parametrize("kind", ["halfspace", "layered"])
def test_fft_deformation_equals_direct_sum(kind: str) -> None:
    """The zero-padded real FFT is the linear (non-periodic) convolution sum_kl D_{i-k,j-l} p_kl to
    1e-12 relative (FFT round-off is ~1e-15); ``out`` is written in place."""
    n = 17
    grid = CupGrid(n, 0.3, H36.geometry.head_radius_m)
    k = ElasticKernel.build(grid, H36.geometry, MAT, kind)
    assert k.fft_shape == (32, 32)  # 2n - 2: the kernel is even (see ElasticKernel.fft_shape)
    p = np.random.default_rng(7).uniform(0, 1e7, (n, n))
    direct = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            direct[i, j] = np.sum(
                k.influence[i - np.arange(n)[:, None] + n - 1, j - np.arange(n)[None, :] + n - 1] * p
            )
    fast = k.deformation(p)
    assert np.max(np.abs(fast - direct)) <= 1e-12 * np.max(np.abs(direct))
    out = np.empty((n, n))
    assert k.deformation(p, out=out) is out
    np.testing.assert_array_equal(out, fast)
    with pytest.raises(InvalidParameterError, match="shape"):
        k.deformation(np.zeros((n, n + 1)))


@pytest.mark.parametrize("n", [17, 65])
def test_direct_pocketfft_deformation_is_bit_identical_to_the_public_scipy_path(
    n: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The deformation through pocketfft directly (session 19) gives the same bits as the public
    scipy.fft wrappers, and a scipy without the private module falls back to those."""
    import hipwear.elasticity as elasticity

    grid = CupGrid(n, 0.4, H28.geometry.head_radius_m)
    k = ElasticKernel.build(grid, H28.geometry, MAT, "layered")
    p = np.random.default_rng(11).uniform(0, 5e7, (n, n))
    assert elasticity._direct_fft_works()  # the installed scipy provides it (else the fast path is lost)
    direct = k.deformation(p)
    monkeypatch.setattr(elasticity, "_DIRECT_FFT", [False])
    public = k.deformation(p)
    np.testing.assert_array_equal(direct, public)
    monkeypatch.setattr(elasticity, "_DIRECT_FFT", [])
    monkeypatch.setattr(elasticity, "_pocketfft", None)
    assert not elasticity._direct_fft_works()
    np.testing.assert_array_equal(k.deformation(p), public)


def test_kernel_cache_ignores_inclination() -> None:
    """The kernel does not depend on the inclination: one cached object per (n, R, bearing, kind)."""
    g = H28.geometry
    k0 = ElasticKernel.build(CupGrid(33, 0.0, g.head_radius_m), g, MAT, "layered")
    k1 = ElasticKernel.build(CupGrid(33, 0.7, g.head_radius_m), g, MAT, "layered")
    k2 = ElasticKernel.build(CupGrid(33, 0.0, g.head_radius_m), g, MAT, "halfspace")
    assert k0 is k1
    assert k0 is not k2
    assert not k0.influence.flags.writeable
    assert k0.self_compliance > k2.self_compliance > 0  # the layered bearing is softer


def test_influence_block_gather_matches_gold() -> None:
    """The jitted dense-block gather equals the NumPy fancy-indexing twin exactly (a copy, no arithmetic)."""
    n = 17
    infl = np.random.default_rng(3).random((2 * n - 1, 2 * n - 1))
    rng = np.random.default_rng(4)
    rows = rng.choice(n * n, 40, replace=False).astype(np.int64)
    cols = rng.choice(n * n, 55, replace=False).astype(np.int64)
    out = np.empty((rows.size, cols.size))
    gather_influence(infl, n, rows, cols, out)
    np.testing.assert_array_equal(out, gather_influence_gold(infl, n, rows, cols))


def test_point_load_deformations_equal_the_fft_convolution() -> None:
    """The direct sum over a few loaded nodes equals the kernel's FFT deformation of that field
    (which the direct-sum test above ties to model.md 6.1), added onto what ``out`` holds."""
    g = H28.geometry
    grid = CupGrid(33, 0.0, g.head_radius_m)
    kernel = ElasticKernel.build(grid, g, MAT, "layered")
    n = grid.n
    rng = np.random.default_rng(5)
    nodes = np.sort(rng.choice(n * n, 7, replace=False)).astype(np.int64)
    nodes[0] = 0  # a corner: the largest offsets, n - 1 both ways
    values = rng.uniform(0.5, 2.0, nodes.size) * 1e6
    field = np.zeros(n * n)
    field[nodes] = values
    base = rng.standard_normal((n, n)) * 1e-9
    out = base.copy()
    add_point_deformations(np.asarray(kernel.influence), n, nodes, values, out)
    expected = base + kernel.deformation(field.reshape(n, n))
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12 * float(np.abs(expected).max()))
