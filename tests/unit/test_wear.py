"""Wear law and wear maps (model.md 7.1-7.2, 3.1 sliding speed, 2 head-grid sampling, 10.2)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import maximum_filter

from hipwear._kernels.wear import sample_cup_field, sample_head_field
from hipwear.errors import InvalidParameterError
from hipwear.gait import head_grid_angles, load_profile, rotation_matrix
from hipwear.grid import CupGrid
from hipwear.reference import sharif_film_factor
from hipwear.wear import (
    CycleWearAccumulator,
    HeadGrid,
    WearLaw,
    WearState,
    contact_mobility,
    cup_field_on_head,
    film_factor,
    head_depth_on_cup,
    sliding_speed,
    wear_mobility,
    wear_rate,
)
from tests.kernels.gold_wear import sample_cup_field_gold, sample_head_field_gold

BETA = np.radians(45.0)
RADIUS = 0.014
STEPS = 100
DT = 0.01
SUPERIOR = np.array([0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def prosim() -> dict[str, np.ndarray]:
    return load_profile("prosim").sample(STEPS)


def _grids(n: int, beta: float = BETA) -> tuple[CupGrid, HeadGrid]:
    cup = CupGrid(n, beta, RADIUS)
    return cup, HeadGrid.matching(cup)


def _angle_from(direction: np.ndarray, grid: CupGrid) -> np.ndarray:
    """Angle (rad) between ``direction`` and each cup node."""
    return np.arccos(np.clip(np.tensordot(direction, grid.r_hat, axes=1), -1.0, 1.0))


def _cap(gamma: np.ndarray, half_angle: float, exponent: float) -> np.ndarray:
    """Hertz-like cap (1 - (gamma/a)^2)^exponent inside gamma < a, 0 outside."""
    return np.clip(1.0 - (gamma / half_angle) ** 2, 0.0, None) ** exponent


def _local_maxima(depth: np.ndarray, periodic_phi: bool, level: float = 0.2) -> list[tuple[int, int]]:
    """Nodes that are the largest of their 3 x 3 neighbourhood and above ``level`` of the maximum."""
    neighbourhood = maximum_filter(depth, size=3, mode=["nearest", "wrap" if periodic_phi else "nearest"])
    peaks = (depth == neighbourhood) & (depth > level * depth.max())
    return [(int(i), int(j)) for i, j in np.argwhere(peaks)]


# ----------------------------------------------------------------------------- law and parameters


@pytest.mark.parametrize(
    ("film_nm", "factor"),
    [(10.0, 4.724), (20.0, 4.724), (30.0, 1.905), (40.0, 1.000), (44.0, 0.808), (58.0, 0.435), (70.0, 0.285)],
)
def test_film_factor_matches_model_table(film_nm: float, factor: float) -> None:
    # model.md 7.1 quotes 3 decimals: 1e-3 covers the rounding.  Below h_0 = 20 nm the floor applies.
    law = WearLaw()
    assert film_factor(film_nm * 1e-9, law) == pytest.approx(factor, abs=1e-3)
    assert film_factor(film_nm * 1e-9, law) == pytest.approx(sharif_film_factor(film_nm * 1e-9), rel=1e-14)


def test_wear_law_defaults_and_si() -> None:
    law = WearLaw()
    assert law.coefficient_si == pytest.approx(1.3e-18, rel=1e-15)  # model.md 7.3: m^3/(N m)
    assert law.roughness_m == pytest.approx(40e-9) and law.floor_thickness_m == pytest.approx(20e-9)
    assert law.power == 2.24 and law.update_interval == 100000
    assert WearLaw(update_interval=5e4).update_interval == 50000  # an integral float is stored as int
    assert WearLaw.from_dict(law.to_dict()).to_dict() == law.to_dict()


@pytest.mark.parametrize(
    ("key", "value", "fragments"),
    [
        ("coefficient", 0.0, ["coefficient", "not positive", "> 0 to 0.001", "mm^3/(N m)"]),
        ("coefficient", -1e-9, ["coefficient", "not positive", "> 0 to 0.001", "mm^3/(N m)"]),
        ("coefficient", 1.0, ["coefficient", "out of range", "0.001", "mm^3/(N m)"]),
        ("roughness", -5.0, ["roughness", "not positive", "> 0 to 1000", "nm"]),
        ("update_interval", 0, ["update_interval", "out of range", "1 to 1e+07", "cycles"]),
        ("update_interval", 2.5, ["update_interval", "integer", "cycles"]),
        ("power", 6.0, ["power", "out of range", "0 to 5"]),
        ("floor_thickness", 0.0, ["floor_thickness", "out of range", "nm"]),
    ],
)
def test_bad_wear_parameters_are_refused_with_range_and_unit(
    key: str, value: float, fragments: list[str]
) -> None:
    with pytest.raises(InvalidParameterError) as err:
        WearLaw(**{key: value})
    assert all(f in str(err.value) for f in fragments), str(err.value)
    law = WearLaw()
    with pytest.raises(InvalidParameterError):
        setattr(law, key, value)  # a dashboard widget setting a bad value: refused, nothing changed
    assert getattr(law, key) == WearLaw.param[key].default


def test_wear_rate_is_archard_with_film_factor_and_refuses_negative_pressure() -> None:
    law = WearLaw(coefficient=2e-9, roughness=30.0, power=2.0, floor_thickness=25.0)
    p, v = np.array([1e6, 5e7]), np.array([0.01, 0.03])
    h = np.array([10e-9, 60e-9])  # below and above the floor
    expected = 2e-18 * p * v * (30e-9 / np.array([25e-9, 60e-9])) ** 2
    np.testing.assert_allclose(wear_rate(p, h, v, law), expected, rtol=1e-14)
    with pytest.raises(InvalidParameterError, match="pressure"):
        wear_rate(np.array([1e6, -1.0]), h, v, law)


def test_contact_mobility_is_the_mobility_where_p_is_positive_and_zero_elsewhere() -> None:
    """The same values as wear_mobility at the pressurised nodes (bit for bit), 0 elsewhere; the
    wear rate is p times it; broadcasting of a scalar speed; bad pressures refused."""
    law = WearLaw()
    rng = np.random.default_rng(7)
    p = np.where(rng.uniform(size=(9, 8)) < 0.4, rng.uniform(0.0, 5e7, (9, 8)), 0.0)
    h = rng.uniform(5e-9, 200e-9, (9, 8))  # below and above the 20 nm floor
    v = rng.uniform(0.0, 0.05, (9, 8))
    got = contact_mobility(p, h, v, law)
    full = wear_mobility(h, v, law)
    assert np.array_equal(got[p > 0], full[p > 0]) and np.all(got[p == 0] == 0.0)
    assert np.array_equal(wear_rate(p, h, v, law), p * full)
    assert np.array_equal(contact_mobility(p, h, 0.02, law)[p > 0], wear_mobility(h, 0.02, law)[p > 0])
    for bad in (-1.0, np.nan):
        q = p.copy()
        q[3, 3] = bad
        with pytest.raises(InvalidParameterError, match="pressure"):
            contact_mobility(q, h, v, law)


# ----------------------------------------------------------------------------- sliding speed


def test_sliding_speed_flexion_and_spin_at_the_superior_point() -> None:
    # model.md 3.1: FE alone slides at R |omega_x| at (90, 90) deg; IE (spin about y) slides 0 there.
    grid = CupGrid(65, BETA, RADIUS)
    i, j = grid.nearest_node(SUPERIOR)
    assert np.degrees([grid.theta[i], grid.phi[j]]) == pytest.approx([90.0, 90.0], abs=1e-12)
    assert sliding_speed(grid, [2.0, 0.0, 0.0])[i, j] == pytest.approx(RADIUS * 2.0, rel=1e-14)
    assert sliding_speed(grid, [0.0, -1.1, 0.0])[i, j] == pytest.approx(0.0, abs=1e-16)


def test_sliding_speed_is_r_times_omega_cross_r_hat_everywhere() -> None:
    # The vector form R |omega x r_hat| against (R2): rounding only, 1e-14 of R |omega|.
    grid = CupGrid(33, BETA, RADIUS)
    omega = np.array([-1.45, 0.8, 0.385])
    vector = RADIUS * np.linalg.norm(np.cross(omega, np.moveaxis(grid.r_hat, 0, -1)), axis=-1)
    np.testing.assert_allclose(sliding_speed(grid, omega), vector, rtol=0, atol=1e-14 * RADIUS * 2.0)


# ----------------------------------------------------------------------------- head grid


def test_head_grid_layout_and_area() -> None:
    cup, head = _grids(65)
    assert head.shape == (65, 128) and head.r_hat.shape == (3, 65, 128)
    assert head.dtheta == head.dphi == cup.dtheta
    assert head.phi[-1] == pytest.approx(2 * np.pi - head.dphi) and head.theta[-1] == pytest.approx(np.pi)
    # Trapezoid in theta of sin: 4 pi (1 - dtheta^2/12 + ...); relative error O(dtheta^2) = 2e-4 at 65.
    assert head.node_area.sum() == pytest.approx(4 * np.pi * RADIUS**2, rel=3e-4)
    np.testing.assert_allclose(np.linalg.norm(head.r_hat, axis=0), 1.0, rtol=1e-15)
    with pytest.raises(InvalidParameterError, match="odd"):
        HeadGrid(64)


# ----------------------------------------------------------------------------- kernels and twins


@pytest.mark.parametrize(
    ("n", "beta_deg", "seed"), [(9, 45.0, 0), (13, 30.3, 1), (37, 45.0, 2), (65, 17.0, 3)]
)
def test_kernels_equal_numpy_twins(n: int, beta_deg: float, seed: int) -> None:
    # Same formulas, different code paths: they differ by rounding of the angles (~1e-16 rad) times
    # the field's jump per cell over the spacing; 1e-12 for O(1) random fields bounds that at n = 65.
    cup, head = _grids(n, np.radians(beta_deg))
    rng = np.random.default_rng(seed)
    for _ in range(3):
        # A random rotation near the one that takes the cup's pole n_cup to phi_H = 0, so the cup
        # covers the head grid's seam.
        turn = np.pi / 2 + cup.inclination
        to_seam = np.array(
            [[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0, 0, 1.0]]
        )
        q = to_seam @ rotation_matrix(rng.uniform(-0.5, 0.5, 3))
        f_cup, f_head = rng.standard_normal(cup.shape), rng.standard_normal(head.shape)
        out_head, out_cup = np.empty(head.shape), np.empty(cup.shape)
        sample_cup_field(f_cup, cup.inclination, cup.dtheta, cup.dphi, q, head.r_hat, -7.0, out_head)
        gold = sample_cup_field_gold(f_cup, cup.inclination, cup.dtheta, cup.dphi, q, head.r_hat, -7.0)
        np.testing.assert_allclose(out_head, gold, rtol=0, atol=1e-12)
        inside = out_head != -7.0
        assert 0.45 < inside.mean() < 0.55  # a hemisphere of the head lies in the cup
        q_t = np.ascontiguousarray(q.T)
        sample_head_field(f_head, head.dtheta, head.dphi, q_t, cup.r_hat, out_cup)
        np.testing.assert_allclose(
            out_cup,
            sample_head_field_gold(f_head, head.dtheta, head.dphi, q_t, cup.r_hat),
            rtol=0,
            atol=1e-12,
        )
        _, phi_h = head_grid_angles(np.tensordot(q_t, cup.r_hat, axes=1))
        assert np.any(phi_h > 2 * np.pi - head.dphi) and np.any(phi_h < head.dphi)  # samples across the seam


def test_identity_rotation_maps_coinciding_nodes_exactly() -> None:
    # beta = 45 deg is a whole number of spacings at n = 65: at Q = I every cup node is a head node
    # (the rim meridians included, by the rim rule) and both transfers are exact up to rounding.
    cup, head = _grids(65)
    shift = round(BETA / cup.dphi)
    rng = np.random.default_rng(5)
    f_cup, f_head = rng.random(cup.shape), rng.random(head.shape)
    on_head = cup_field_on_head(f_cup, np.eye(3), cup, head)
    on_cup = head_depth_on_cup(f_head, np.eye(3), cup, head)
    # The pole rows are one point each (a physical field has one value there): compare without them.
    rows = slice(1, -1)
    np.testing.assert_allclose(on_head[rows, shift : shift + cup.n], f_cup[rows], rtol=0, atol=1e-13)
    np.testing.assert_allclose(on_cup[rows], f_head[rows, shift : shift + cup.n], rtol=0, atol=1e-13)
    assert np.all(on_head[rows, shift + cup.n :] == 0.0) and np.all(on_head[rows, :shift] == 0.0)


def test_head_sampling_across_the_seam_is_periodic() -> None:
    # A field that is linear in phi_H within the seam cell is reproduced exactly by bilinear sampling.
    cup, head = _grids(33, 0.0)  # phi in [0, pi]: rotate about z to put cup nodes across phi_H = 0
    half = 0.5 * head.dphi
    q = np.array([[np.cos(half), -np.sin(half), 0.0], [np.sin(half), np.cos(half), 0.0], [0.0, 0.0, 1.0]])
    f_head = np.zeros(head.shape)
    f_head[:, 0] = 1.0  # hat at phi_H = 0: the cells either side of the seam interpolate to 0.5
    sampled = head_depth_on_cup(f_head, q, cup, head)
    # cup phi = 0 sits at phi_H = -dphi/2 = 2 pi - dphi/2: halfway between node m-1 and node 0
    np.testing.assert_allclose(sampled[1:-1, 0], 0.5, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- accumulation


def test_archard_closed_form_over_one_cycle(prosim: dict[str, np.ndarray]) -> None:
    # Constant p, v, h: every cup node gets k_w p v F(h) Dt x 100 and so does every head node that
    # stays in the cup all cycle (bilinear of a constant is the constant); 1e-12 allows rounding.
    cup, head = _grids(33)
    law = WearLaw()
    p, v, h = 40e6, 0.02, 30e-9
    rate = wear_rate(np.full(cup.shape, p), h, np.full(cup.shape, v), law)
    acc = CycleWearAccumulator(cup, head)
    for q in prosim["Q"]:
        acc.add_step(rate, q, DT)
    expected = law.coefficient_si * p * v * (40.0 / 30.0) ** 2.24 * DT * STEPS
    np.testing.assert_allclose(acc.cup_depth, expected, rtol=1e-12)
    assert acc.head_depth.max() == pytest.approx(expected, rel=1e-12)
    assert acc.steps == STEPS


@pytest.mark.parametrize("exponent", [0.5, 1.5], ids=["hertz", "smooth"])
@pytest.mark.parametrize("n", [65, 129])
def test_head_volume_equals_cup_volume(prosim: dict[str, np.ndarray], n: int, exponent: float) -> None:
    # model.md 7.2 / issue 4 acceptance 1: |V_head - V_cup| / V_cup < 1 %.  A Hertz-shaped
    # (exponent 0.5) or smoother (1.5) cap of 25 deg at the superior point, ProSim rotation.
    # Measured: 5.3e-5 (65) and 4.6e-5 (129) for the Hertz cap; 8.5e-5 and 4.9e-5 for the smooth
    # one (quadrature of the two grids plus bilinear interpolation, O(h^1.5..2)); 1e-3 keeps a
    # 10x margin under the model's 1 % and would catch a lost or double-counted row or seam.
    cup, head = _grids(n)
    rate = 1e-9 * _cap(_angle_from(SUPERIOR, cup), np.radians(25.0), exponent)
    acc = CycleWearAccumulator(cup, head)
    for q in prosim["Q"]:
        acc.add_step(rate, q, DT)
    v_cup, v_head = acc.volumes()
    assert v_cup > 0
    assert abs(v_head - v_cup) / v_cup < 1e-3


def _prosim_cycle(
    cup: CupGrid,
    head: HeadGrid,
    prosim: dict[str, np.ndarray],
    half_angle_deg: float = 15.0,
    film_m: float | None = None,
) -> CycleWearAccumulator:
    """One ProSim cycle with a quasi-static contact model, for the scar shapes of model.md 10.2.

    Pressure: Hertz cap along F, half-angle ``half_angle_deg`` at 3000 N scaling as F^(1/3),
    p_0 = 3F/(2 pi a^2).  Film: ``film_m`` (m) at every step if given, else the quasi-static
    Hamrock-Dowson-like h_c = 44 nm (|omega x F_hat| / 2 rad/s)^0.64 (|F| / 3000 N)^-0.22
    (model.md 10.4, 28 mm head), floored by the law at h_0.  A stand-in for the EHL solution.
    """
    law = WearLaw()
    acc = CycleWearAccumulator(cup, head)
    for force, omega, q in zip(prosim["F"], prosim["omega"], prosim["Q"], strict=True):
        load = float(np.linalg.norm(force))
        direction = force / load
        half_angle = np.radians(half_angle_deg) * (load / 3000.0) ** (1.0 / 3.0)
        p0 = 3.0 * load / (2.0 * np.pi * (half_angle * cup.radius) ** 2)
        pressure = p0 * _cap(_angle_from(direction, cup), half_angle, 0.5)
        if film_m is None:
            entrainment = np.linalg.norm(np.cross(omega, direction))
            film = 44e-9 * (entrainment / 2.0) ** 0.64 * (load / 3000.0) ** -0.22
        else:
            film = film_m
        acc.add_step(wear_rate(pressure, film, sliding_speed(cup, omega), law), q, DT)
    return acc


def test_head_scar_has_two_lobes_and_cup_scar_one(prosim: dict[str, np.ndarray]) -> None:
    # model.md 10.2: head lobes near the head points under the load at the load peaks (t = 0.12,
    # FE = +24 deg: theta_H = 113.7, phi_H = 87.0 deg; t = 0.5, FE = -15 deg: (75, 90) deg).
    # Measured at 65: lobes at (78.8, 90) and (115.3, 90) deg, 71 % of the first, dip 44 % between.
    # The t = 0.5 lobe sits inside its load point because that is FE's turning point: no head point
    # beyond it passes under the load.  5 deg (two spacings) allows that pull and the grid.
    cup, head = _grids(65)
    acc = _prosim_cycle(cup, head, prosim)
    profile = load_profile("prosim")
    expected = [head_grid_angles(profile.rotation(t).T @ SUPERIOR) for t in (0.5, 0.12)]
    lobes = sorted(_local_maxima(acc.head_depth, periodic_phi=True))
    assert len(lobes) == 2, lobes
    for (i, j), (theta_h, phi_h) in zip(lobes, expected, strict=True):
        assert abs(head.theta[i] - theta_h) <= np.radians(5.0)
        assert abs(head.phi[j] - phi_h) <= np.radians(5.0)
    (i0, j0), (i1, _) = lobes
    smaller = min(acc.head_depth[i0, j0], acc.head_depth[lobes[1]])
    assert acc.head_depth[i0:i1, j0].min() < 0.8 * smaller  # separated: a real dip between them
    peaks = _local_maxima(acc.cup_depth, periodic_phi=False)
    assert len(peaks) == 1
    assert np.degrees([cup.theta[peaks[0][0]], cup.phi[peaks[0][1]]]) == pytest.approx([90.0, 90.0], abs=3.0)
    v_cup, v_head = acc.volumes()
    assert abs(v_head - v_cup) / v_cup < 1e-3
    assert acc.cup_depth.max() > acc.head_depth.max()  # model.md 10.2: the cup scar is concentrated


@pytest.mark.parametrize(
    ("half_angle_deg", "film_m", "lobes"),
    [(23.4, 37e-9, 1), (12.5, 37e-9, 2), (23.4, None, 2)],
    ids=["dry-width-constant-film", "narrow-constant-film", "dry-width-quasi-static-film"],
)
def test_head_lobes_need_a_narrow_contact_or_a_thin_film_at_the_turning_point(
    prosim: dict[str, np.ndarray], half_angle_deg: float, film_m: float | None, lobes: int
) -> None:
    # Why the EHL head scar is one lobe (README, issue 4 acceptance 4).  The head point under the
    # load at t = 0.5 (FE = -15 deg, FE's turning point) and the one at t = 0.12 are 39 deg apart.
    # With the contact of the layered dry solution (23.4 deg half-angle at 3000 N, Head 28,
    # model.md 6.5) and a film constant over the cycle (the transient EHL film: h_c 34.5-37.4 nm
    # from t = 0.15 to 0.55 s, Head 28, 65 nodes), the two load points' wear merges into one lobe
    # (measured at 65: one maximum at theta_H = 92.8 deg).  It splits into two when the contact is
    # narrower (12.5 deg: lobes at 84.4 and 104.1 deg, 98 %) or when the film thins at the turning point,
    # where the entrainment |omega x F_hat| drops to 0.28 rad/s (quasi-static film: lobes at 90.0
    # and 112.5 deg, the second 73 % of the first).  Counted as maxima above 20 % of the largest.
    cup, head = _grids(65)
    acc = _prosim_cycle(cup, head, prosim, half_angle_deg=half_angle_deg, film_m=film_m)
    assert len(_local_maxima(acc.head_depth, periodic_phi=True)) == lobes
    v_cup, v_head = acc.volumes()
    assert abs(v_head - v_cup) / v_cup < 1e-3


def test_head_map_round_trip_at_fixed_rotation() -> None:
    # Deposit a cup field on the head at Q, sample the head map back at the same Q: two bilinear
    # interpolations, each off by <= (h^2/8)(|f_tt| + |f_pp|) to leading order, with |f''| <= 1/sigma^2
    # for a Gaussian of width sigma: the round trip is within h^2/(2 sigma^2), 4.0e-2 (65) and 9.9e-3
    # (129) of the peak for sigma = 10 deg.  Measured 2.8e-2 and 8.3e-3, ratio 3.4 (second order:
    # the test asks > 3).  The field is < 1e-12 near the rim, where head nodes just outside the cup
    # would miss it.
    q = load_profile("prosim").rotation(0.12)
    sigma = np.radians(10.0)
    errors = []
    for n in (65, 129):
        cup, head = _grids(n)
        field = np.exp(-0.5 * (_angle_from(SUPERIOR, cup) / sigma) ** 2)
        acc = CycleWearAccumulator(cup, head)
        acc.add_step(field, q, 1.0)
        back = head_depth_on_cup(acc.head_depth, q, cup, head)
        errors.append(np.abs(back - field).max())
        assert errors[-1] < 0.5 * cup.dtheta**2 / sigma**2
    assert errors[0] / errors[1] > 3.0


def test_wear_state_updates_and_kw_n_scaling(prosim: dict[str, np.ndarray]) -> None:
    # W4: at frozen geometry wear depends on k_w and N only through k_w N (model.md 10.3).
    cup, head = _grids(33)
    maps = []
    for coefficient in (1.3e-9, 2.6e-9):
        acc = CycleWearAccumulator(cup, head)
        rate = wear_rate(
            40e6 * _cap(_angle_from(SUPERIOR, cup), 0.4, 0.5), 35e-9, 0.02, WearLaw(coefficient=coefficient)
        )
        for q in prosim["Q"][::10]:
            acc.add_step(rate, q, 10 * DT)
        maps.append(acc.maps())
    one, two = WearState(cup, head), WearState(cup, head)
    for _ in range(4):
        one.update(*maps[0], 100000)
    two.update(*maps[1], 200000)
    assert one.cycles == 400000 and two.cycles == 200000
    np.testing.assert_allclose(one.cup_depth, two.cup_depth, rtol=1e-12, atol=0)
    np.testing.assert_allclose(one.volumes(), two.volumes(), rtol=1e-12)
    np.testing.assert_allclose(one.max_depths(), [one.cup_depth.max(), one.head_depth.max()])
    q = prosim["Q"][12]
    gap = one.depth_on_cup(q)
    np.testing.assert_allclose(
        gap, one.cup_depth + head_depth_on_cup(one.head_depth, q, cup, head), rtol=1e-15
    )
    with pytest.raises(InvalidParameterError, match="cycles"):
        one.update(*maps[0], 0)
    with pytest.raises(InvalidParameterError, match="shape"):
        one.update(maps[0][1], maps[0][1], 1)


def test_transfers_refuse_buffers_the_kernels_cannot_write() -> None:
    # The kernels do not check bounds: a wrong buffer must be refused before they run.
    cup, head = _grids(17)
    with pytest.raises(InvalidParameterError, match="shape"):
        cup_field_on_head(np.zeros(cup.shape), np.eye(3), cup, head, out=np.empty((17, 17)))
    with pytest.raises(InvalidParameterError, match="contiguous"):
        head_depth_on_cup(np.zeros(head.shape), np.eye(3), cup, head, out=np.empty((17, 34))[:, ::2])
    with pytest.raises(InvalidParameterError, match=r"\(3, 3\)"):
        head_depth_on_cup(np.zeros(head.shape), np.eye(2), cup, head)
    with pytest.raises(InvalidParameterError, match="finite"):
        wear_rate(np.array([np.nan]), 30e-9, 0.01, WearLaw())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_support_cone_sampler_equals_the_full_sampler_for_a_contact_sized_field(seed: int) -> None:
    """A cup field that is 0 outside a contact-sized patch (a wear rate) sampled on the head by
    the cone-limited kernel (session 19: no angles for head nodes far from the patch) gives the
    full kernel's values to the bit; an all-zero field gives zeros; a field over the whole cup
    (a cone wider than the hemisphere: nothing skipped) the full kernel's values too."""
    import hipwear.wear as wear_module

    cup, head = _grids(65)
    rng = np.random.default_rng(seed)
    f = np.zeros(cup.shape)
    i0, j0 = rng.integers(15, 50, 2)
    f[i0 - 8 : i0 + 9, j0 - 8 : j0 + 9] = rng.random((17, 17))
    q = rotation_matrix(rng.uniform(-0.6, 0.6, 3))
    full = np.empty(head.shape)
    sample_cup_field(f, cup.inclination, cup.dtheta, cup.dphi, q, head.r_hat, 0.0, full)
    assert np.count_nonzero(full) > 50
    support = wear_module._support_cone(f, cup)
    assert support is not None and support[1] > 0.5  # a cone of less than 60 degrees
    np.testing.assert_array_equal(cup_field_on_head(f, q, cup, head), full)
    assert not np.any(cup_field_on_head(np.zeros(cup.shape), q, cup, head))
    whole = rng.random(cup.shape)
    wide = wear_module._support_cone(whole, cup)
    assert wide is not None and wide[1] < 0.0
    sample_cup_field(whole, cup.inclination, cup.dtheta, cup.dphi, q, head.r_hat, 0.0, full)
    np.testing.assert_array_equal(cup_field_on_head(whole, q, cup, head), full)
