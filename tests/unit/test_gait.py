"""Gait profiles, head rotation and angular velocity (hipwear.gait; model.md 1.4, 3.1, 8).

Every test states its tolerance and why.  The reference tables of model.md 8.2/8.3 are copied
verbatim below; they round F to 1 N, angles to 0.01 deg and omega to 0.001 rad/s.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hipwear.errors import InvalidParameterError
from hipwear.gait import (
    BUILTIN_PROFILES,
    GAIT_DIR,
    PROFILE_COLUMNS,
    GaitProfile,
    InvalidProfileError,
    builtin_profile_table,
    cup_point_on_head,
    head_grid_angles,
    head_point_in_cup,
    load_profile,
    rotation_matrix,
    twin_peak_load,
    write_builtin_profiles,
)
from hipwear.grid import CupGrid

# model.md 8.2: t, F, FE, IE, w_x, w_y, w_z (AA = 0)
PROSIM_TABLE = """
0.00 300 30.00 0.00 0.000 0.950 0.548
0.05 1507 28.90 3.09 -0.762 0.913 0.504
0.10 2820 25.70 5.88 -1.450 0.799 0.385
0.15 2835 20.73 8.09 -1.996 0.603 0.228
0.20 2300 14.45 9.51 -2.347 0.328 0.085
0.25 1836 7.50 10.00 -2.467 0.000 0.000
0.30 1512 0.55 9.51 -2.347 -0.339 -0.003
0.35 1667 -5.73 8.09 -1.996 -0.641 0.064
0.40 2123 -10.70 5.88 -1.450 -0.872 0.165
0.45 2615 -13.90 3.09 -0.762 -1.012 0.251
0.50 3000 -15.00 0.00 -0.000 -1.059 0.284
0.55 1906 -13.90 -3.09 0.762 -1.012 0.251
0.60 550 -10.70 -5.88 1.450 -0.872 0.165
0.65 300 -5.73 -8.09 1.996 -0.641 0.064
0.70 300 0.55 -9.51 2.347 -0.339 -0.003
0.75 300 7.50 -10.00 2.467 0.000 0.000
0.80 300 14.45 -9.51 2.347 0.328 0.085
0.85 300 20.73 -8.09 1.996 0.603 0.228
0.90 300 25.70 -5.88 1.450 0.799 0.385
0.95 300 28.90 -3.09 0.762 0.913 0.504
"""

# model.md 8.3: t, F, FE, AA, IE, w_x, w_y, w_z
ISO_TABLE = """
0.00 300 25.00 -0.84 -5.85 0.009 0.798 -0.230
0.05 1507 23.95 -2.27 -4.00 -0.703 0.779 -0.135
0.10 2820 20.89 -3.32 -2.15 -1.350 0.687 -0.049
0.15 2835 16.14 -3.90 -0.47 -1.871 0.542 0.039
0.20 2300 10.14 -3.96 0.85 -2.216 0.366 0.142
0.25 1836 3.50 -3.48 1.71 -2.345 0.187 0.269
0.30 1512 -3.14 -2.51 2.00 -2.242 0.023 0.412
0.35 1667 -9.14 -1.15 1.71 -1.912 -0.117 0.554
0.40 2123 -13.89 0.47 0.85 -1.383 -0.233 0.668
0.45 2615 -16.95 2.19 -0.47 -0.708 -0.334 0.727
0.50 3000 -18.00 3.84 -2.15 0.042 -0.425 0.712
0.55 1906 -16.95 5.27 -4.00 0.789 -0.499 0.612
0.60 550 -13.89 6.32 -5.85 1.455 -0.534 0.431
0.65 300 -9.14 6.90 -7.53 1.971 -0.504 0.196
0.70 300 -3.14 6.96 -8.85 2.289 -0.387 -0.054
0.75 300 3.50 6.48 -9.71 2.381 -0.186 -0.269
0.80 300 10.14 5.51 -10.00 2.242 0.073 -0.406
0.85 300 16.14 4.15 -9.71 1.893 0.342 -0.451
0.90 300 20.89 2.53 -8.85 1.369 0.572 -0.416
0.95 300 23.95 0.81 -7.53 0.721 0.729 -0.331
"""


def _table(text: str) -> np.ndarray:
    return np.array([[float(v) for v in line.split()] for line in text.strip().splitlines()])


def _spec_tables() -> dict[str, dict[str, np.ndarray]]:
    p, i = _table(PROSIM_TABLE), _table(ISO_TABLE)
    zeros = np.zeros(len(p))
    return {
        "prosim": {"t": p[:, 0], "F": p[:, 1], "angles": np.column_stack([p[:, 2], zeros, p[:, 3]]),
                   "omega": p[:, 4:7]},
        "iso14242": {"t": i[:, 0], "F": i[:, 1], "angles": i[:, 2:5], "omega": i[:, 5:8]},
    }  # fmt: skip


@pytest.fixture(scope="module", params=BUILTIN_PROFILES)
def builtin(request: pytest.FixtureRequest) -> GaitProfile:
    return load_profile(request.param)


def _fe_only_profile(n: int = 100) -> GaitProfile:
    t = np.arange(n) / n
    force = np.column_stack([0 * t, 1000.0 + 0 * t, 0 * t])
    angles = np.column_stack([7.5 + 22.5 * np.cos(2 * np.pi * t), 0 * t, 0 * t])
    return GaitProfile(t, force, angles, name="fe_only")


# ----------------------------------------------------------------------------- shipped files


def test_shipped_csv_equals_generator(tmp_path: Path) -> None:
    """The files in assets/gait are exactly what write_builtin_profiles() writes (byte for byte)."""
    for path in write_builtin_profiles(tmp_path):
        shipped = GAIT_DIR / path.name
        assert shipped.read_text(encoding="utf-8") == path.read_text(encoding="utf-8"), path.name


def test_builtin_reproduces_analytic_curves(builtin: GaitProfile) -> None:
    """Periodic spline through the 400 shipped rows vs the analytic curves, on a 20000-point grid.

    Tolerances: < 1e-3 deg and < 1 N (the brief); measured 7e-7 deg and 0.32 N (the load error
    comes from the jump of F'' at the PCHIP knots, O(h^2)).
    """
    t = np.linspace(0.0, 1.0, 20001)[:-1]
    w = 2 * np.pi
    if builtin.name == "prosim":
        ref = np.column_stack([7.5 + 22.5 * np.cos(w * t), 0 * t, 10 * np.sin(w * t)])
    else:
        ref = np.column_stack(
            [3.5 + 21.5 * np.cos(w * t), 1.5 - 5.5 * np.cos(w * (t - 0.18)), -4 + 6 * np.cos(w * (t - 0.30))]
        )
    assert np.abs(np.degrees(builtin.angles(t)) - ref).max() < 1e-3
    force = builtin.load(t)
    assert np.abs(force[:, 1] - twin_peak_load(t)).max() < 1.0
    assert np.all(force[:, [0, 2]] == 0.0)


def test_twin_peak_load_knots_and_swing() -> None:
    """model.md 8.1: PCHIP passes through the knots (1e-9 N, rounding) and is 300 N on [0.62, 1]."""
    knots_t = [0.0, 0.04, 0.08, 0.12, 0.20, 0.31, 0.42, 0.50, 0.56, 0.62, 1.0]
    knots_f = [300, 1200, 2450, 3000, 2300, 1500, 2300, 3000, 1650, 300, 300]
    assert np.allclose(twin_peak_load(knots_t), knots_f, rtol=0, atol=1e-9)
    assert np.allclose(twin_peak_load(np.linspace(0.62, 1.0, 50)), 300.0, rtol=0, atol=1e-9)
    # periodic: one-period shift gives the same values
    t = np.linspace(0, 1, 101)
    assert np.allclose(twin_peak_load(t + 1.0), twin_peak_load(t), rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- spec tables


@pytest.mark.parametrize("name", BUILTIN_PROFILES)
def test_spec_tables(name: str) -> None:
    """Every tabulated row of model.md 8.2 / 8.3.

    Tolerances: omega 1e-3 rad/s (table rounds to 5e-4; spline error ~1e-5), F 1 N (table rounds to
    0.5 N; spline 0.32 N), angles 0.01 deg (table rounds to 0.005 deg).
    """
    spec = _spec_tables()[name]
    prof = load_profile(name)
    t = spec["t"]
    force = prof.load(t)
    assert np.abs(force[:, 1] - spec["F"]).max() < 1.0
    assert np.abs(np.degrees(prof.angles(t)) - spec["angles"]).max() < 0.01
    assert np.abs(prof.angular_velocity(t) - spec["omega"]).max() < 1e-3


# ----------------------------------------------------------------------------- rotation


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_rotation_matrix_is_cardan_product() -> None:
    """Q = Rx(FE) Rz(AA) Ry(IE) with the textbook matrices (1e-15: rounding of a 3x3 product)."""
    rng = np.random.default_rng(1)
    angles = rng.uniform(-1.5, 1.5, size=(20, 3))
    q = rotation_matrix(angles)
    for a, qk in zip(angles, q, strict=True):
        assert np.allclose(qk, _rx(a[0]) @ _rz(a[1]) @ _ry(a[2]), rtol=0, atol=1e-15)


def test_rotation_periodic_orthogonal(builtin: GaitProfile) -> None:
    """Q(t) periodic and a proper rotation, to 1e-12 (rounding; Q comes from periodic angles)."""
    t = np.linspace(0.0, 1.0, 401)
    q = builtin.rotation(t)
    assert q.shape == (401, 3, 3)
    assert np.abs(builtin.rotation(0.0) - builtin.rotation(builtin.period)).max() < 1e-12
    assert np.abs(builtin.rotation(t + builtin.period) - q).max() < 1e-12
    assert np.abs(builtin.rotation(t - 3 * builtin.period) - q).max() < 1e-12
    assert np.abs(q @ np.swapaxes(q, 1, 2) - np.eye(3)).max() < 1e-12
    assert np.abs(np.linalg.det(q) - 1.0).max() < 1e-12


def test_angular_velocity_matches_finite_differences_of_q(builtin: GaitProfile) -> None:
    """W = dQ/dt Q^T (central differences, h = 1e-5 s) is skew and omega = (W32, W13, W21).

    Tolerance 1e-6 rad/s: truncation h^2 |Q'''| / 6 ~ 1e-9 and rounding 1e-16 / h ~ 1e-11.
    """
    t = np.linspace(0.0, 1.0, 101)[:-1]
    h = 1e-5
    dq = (builtin.rotation(t + h) - builtin.rotation(t - h)) / (2 * h)
    w = dq @ np.swapaxes(builtin.rotation(t), 1, 2)
    assert np.abs(w + np.swapaxes(w, 1, 2)).max() < 1e-6
    omega_fd = np.stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]], axis=-1)
    assert np.abs(builtin.angular_velocity(t) - omega_fd).max() < 1e-6


def test_angle_rates_are_spline_derivatives(builtin: GaitProfile) -> None:
    """Analytic rates vs the analytic curves' derivatives: < 1e-4 rad/s (spline error O(h^3))."""
    t = np.linspace(0.0, 1.0, 1001)
    w = 2 * np.pi
    if builtin.name == "prosim":
        ref = np.column_stack([-22.5 * w * np.sin(w * t), 0 * t, 10 * w * np.cos(w * t)])
    else:
        ref = np.column_stack(
            [-21.5 * w * np.sin(w * t), 5.5 * w * np.sin(w * (t - 0.18)), -6 * w * np.sin(w * (t - 0.30))]
        )
    assert np.abs(builtin.angle_rates(t) - np.radians(ref)).max() < 1e-4


# ----------------------------------------------------------------------------- derived quantities


def _cycle_quantities(prof: GaitProfile) -> dict[str, float]:
    t = np.linspace(0.0, prof.period, 100001)[:-1]  # rectangle rule = trapezoid for periodic data
    force = np.linalg.norm(prof.load(t), axis=1)
    omega = prof.angular_velocity(t)
    speed = np.linalg.norm(omega, axis=1)
    return {
        "mean_F": force.mean(),
        "int_F_wxy": (force * np.hypot(omega[:, 0], omega[:, 2])).mean() * prof.period,
        "mean_w": speed.mean(),
        "max_w": speed.max(),
    }


def test_derived_cycle_quantities() -> None:
    """model.md 8.2/8.3 derived numbers.

    Kinematic ones within the spec's rounding (0.005 rad/s).  The load-weighted ones differ from the
    spec by more: the spec's 1361 N / 2046 / 2065 N rad match a non-periodic scipy PCHIP (end slope
    18125 N/s at t = 0, a kink: 1360.8 N, 2046.1 N rad); the periodic PCHIP of model.md 8.1 (slope
    0 at heel strike) gives 1358.42 N, 2044.59 and 2064.00 N rad.  Checked against those values to
    0.05 (quadrature and spline error), and against the spec within 3 N / 2 N rad.
    """
    pro = _cycle_quantities(load_profile("prosim"))
    iso = _cycle_quantities(load_profile("iso14242"))
    assert abs(pro["mean_w"] - 1.85) < 0.005
    assert abs(pro["max_w"] - 2.47) < 0.005
    assert abs(iso["mean_w"] - 1.70) < 0.005
    assert abs(pro["mean_F"] - 1358.42) < 0.05 and abs(iso["mean_F"] - 1358.42) < 0.05
    assert abs(pro["int_F_wxy"] - 2044.59) < 0.05
    assert abs(iso["int_F_wxy"] - 2064.00) < 0.05
    assert (
        abs(pro["mean_F"] - 1361) < 3
        and abs(pro["int_F_wxy"] - 2046) < 2
        and abs(iso["int_F_wxy"] - 2065) < 2
    )


# ----------------------------------------------------------------------------- kinematics options


def test_exact_equals_fixed_axes_for_flexion_only() -> None:
    """With FE only (AA = IE = 0) both conventions give (FE', 0, 0): exact equality to 1e-15."""
    prof = _fe_only_profile()
    t = np.linspace(0, 1, 57)
    exact, fixed = prof.angular_velocity(t), prof.angular_velocity(t, kinematics="fixed_axes")
    assert np.abs(exact - fixed).max() < 1e-15
    assert np.all(exact[:, 1:] == 0.0)


def test_exact_minus_fixed_axes_is_sin_fe_ie_rate() -> None:
    """ProSim (AA = 0): exact - fixed = IE' (0, cos FE - 1, sin FE), to 1e-12 (same spline values).

    This is the sin(FE) IE' difference of model.md 1.4 (omega_z up to 0.55 rad/s at FE = 30 deg).
    """
    prof = load_profile("prosim")
    t = np.linspace(0, 1, 201)
    diff = prof.angular_velocity(t) - prof.angular_velocity(t, "fixed_axes")
    fe, d_ie = prof.angles(t)[:, 0], prof.angle_rates(t)[:, 2]
    assert np.abs(diff[:, 0]).max() < 1e-12
    assert np.abs(diff[:, 1] - d_ie * (np.cos(fe) - 1)).max() < 1e-12
    assert np.abs(diff[:, 2] - d_ie * np.sin(fe)).max() < 1e-12
    assert abs(diff[0, 2] - 0.548) < 1e-3  # the spec's 0.55 rad/s at heel strike
    with pytest.raises(InvalidParameterError, match="kinematics"):
        prof.angular_velocity(0.1, kinematics="euler")


def test_sliding_sanity_at_superior_point() -> None:
    """model.md 3.1: FE alone slides AP, U = -R omega_x e_theta at (0, 1, 0); IE alone: U = 0.

    Exact identities of the cross product: 1e-15 m/s.
    """
    radius = 0.014
    r_sup = np.array([0.0, 1.0, 0.0])
    e_theta = np.array([0.0, 0.0, -1.0])  # (cos th cos ph, cos th sin ph, -sin th) at (90, 90) deg
    prof = _fe_only_profile()
    omega = prof.angular_velocity(0.2)
    assert abs(omega[0]) > 1.0
    u = np.cross(omega, radius * r_sup)
    assert np.abs(u - (-radius * omega[0] * e_theta)).max() < 1e-15
    t = np.arange(100) / 100
    ie_only = GaitProfile(
        t, np.tile([0.0, 1000.0, 0.0], (100, 1)), np.column_stack([0 * t, 0 * t, 10 * np.sin(2 * np.pi * t)])
    )
    omega_ie = ie_only.angular_velocity(0.1)
    assert abs(omega_ie[1]) > 0.5
    assert np.abs(np.cross(omega_ie, radius * r_sup)).max() < 1e-15


def test_vectorised_shapes_and_sample() -> None:
    """Scalars give (3,), (3, 3); arrays stack time first; sample() uses t_k = k / n * period."""
    prof = load_profile("iso14242")
    assert prof.load(0.3).shape == (3,) and prof.angles(0.3).shape == (3,)
    assert prof.rotation(0.3).shape == (3, 3) and prof.angular_velocity(0.3).shape == (3,)
    t = np.linspace(0, 1, 7)
    assert prof.load(t).shape == (7, 3) and prof.rotation(t).shape == (7, 3, 3)
    s = prof.sample(100)
    assert set(s) == {"t", "F", "angles", "Q", "omega"}
    assert np.allclose(s["t"], np.arange(100) / 100, rtol=0, atol=1e-15)
    assert s["F"].shape == (100, 3) and s["Q"].shape == (100, 3, 3) and s["omega"].shape == (100, 3)
    assert np.array_equal(s["omega"][17], prof.angular_velocity(s["t"][17]))
    with pytest.raises(InvalidParameterError):
        prof.sample(0)


def test_profile_is_frozen_and_read_only() -> None:
    prof = load_profile("prosim")
    with pytest.raises(dataclasses.FrozenInstanceError):
        prof.period = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        prof.force[0, 1] = 0.0
    assert prof.t.shape == (400,) and prof.name == "prosim"


# ----------------------------------------------------------------------------- head grid helpers


def test_head_cup_maps_are_inverse_and_identity_at_zero() -> None:
    """Round trip Q^T Q r = r and Q = I at zero angles (1e-14: rounding)."""
    grid = CupGrid(17, inclination=np.radians(45.0))
    q = load_profile("iso14242").rotation(0.37)
    r_head = cup_point_on_head(q, grid.r_hat)
    assert r_head.shape == grid.r_hat.shape
    assert np.abs(head_point_in_cup(q, r_head) - grid.r_hat).max() < 1e-14
    assert np.abs(np.linalg.norm(r_head, axis=0) - 1.0).max() < 1e-14
    assert np.abs(cup_point_on_head(rotation_matrix([0.0, 0.0, 0.0]), grid.r_hat) - grid.r_hat).max() == 0.0


def test_head_grid_angles_convention() -> None:
    """At zero rotation the head angles are the cup-grid angles (phi mod 2 pi); phi_H in [0, 2 pi)."""
    grid = CupGrid(33, inclination=np.radians(45.0))
    theta_h, phi_h = head_grid_angles(grid.r_hat)
    th, ph = np.meshgrid(grid.theta, grid.phi, indexing="ij")
    interior = (th > 1e-9) & (th < np.pi - 1e-9)  # phi is undefined at the poles
    assert np.abs(theta_h - th).max() < 1e-14
    dphi = np.angle(np.exp(1j * (phi_h - ph)))
    assert np.abs(dphi[interior]).max() < 1e-14
    assert phi_h.min() >= 0.0 and phi_h.max() < 2 * np.pi
    # a direction just below the +x axis (azimuth -1e-17) must map to 0, not to 2 pi
    theta1, phi1 = head_grid_angles(np.array([1.0, -1e-17, 0.0]))
    assert 0.0 <= phi1 < 2 * np.pi and abs(theta1 - np.pi / 2) < 1e-15
    # superior point: (theta, phi) = (90, 90) deg (model.md 1.1)
    t2, p2 = head_grid_angles(np.array([[0.0], [1.0], [0.0]]))
    assert np.allclose([t2[0], p2[0]], [np.pi / 2, np.pi / 2], rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- user files


def _write(path: Path, rows: np.ndarray, header: str = ",".join(PROFILE_COLUMNS), extra: str = "") -> Path:
    text = "# test profile\n" + extra + header + "\n"
    text += "\n".join(",".join(f"{v:.9g}" for v in row) for row in rows) + "\n"
    path.write_text(text, encoding="utf-8")
    return path


def _rows(n: int = 50) -> np.ndarray:
    return builtin_profile_table("prosim", n)


def test_user_file_round_trip_and_closing_row(tmp_path: Path) -> None:
    """A user CSV (columns reordered, closing row at t = period, period header) loads.

    Tolerances: 1e-8 relative (the file carries 9 significant digits); the 1.2 s profile is the
    same table with t scaled, so the spline is the same curve in t / period (1e-12, rounding).
    """
    rows = _rows(50)
    order = [6, 0, 2, 1, 3, 4, 5]
    closing = np.vstack([rows, rows[:1] + np.array([1.0, 0, 0, 0, 0, 0, 0])])
    path = _write(tmp_path / "mine.csv", closing[:, order], ",".join(PROFILE_COLUMNS[k] for k in order))
    prof = load_profile(path)
    assert prof.name == "mine" and prof.t.shape == (50,)
    assert np.allclose(prof.force, rows[:, 1:4], rtol=1e-8, atol=0)
    scaled = rows * [1.2, 1, 1, 1, 1, 1, 1]
    prof12 = load_profile(_write(tmp_path / "slow.csv", scaled, extra="# period_s = 1.2\n"))
    assert prof12.period == 1.2
    assert np.abs(prof12.angles(0.6) - prof.angles(0.5)).max() < 1e-12
    coarse = load_profile(_write(tmp_path / "coarse.csv", _rows(10)))  # smooth but coarse: accepted
    assert coarse.t.size == 10


CASES = {
    # name: (how to break the table, expected pieces of the message)
    "missing column": (lambda r: (r[:, :6], "t,Fx,Fy,Fz,FE,AA"), ["column 'IE'", "missing", "file line 2"]),
    "unknown column": (
        lambda r: (np.column_stack([r, r[:, 0]]), "t,Fx,Fy,Fz,FE,AA,IE,IE_deg"),
        ["column 'IE_deg'", "unknown"],
    ),
    "repeated column": (
        lambda r: (np.column_stack([r, r[:, 6]]), "t,Fx,Fy,Fz,FE,AA,IE,IE"),
        ["'IE'", "repeated"],
    ),
    "nan cell": (lambda r: (_set(r, 4, 4, np.nan), None), ["row 5 (file line 7)", "column 'FE'", "finite"]),
    "inf cell": (lambda r: (_set(r, 9, 2, np.inf), None), ["row 10", "column 'Fy'"]),
    "t not at 0": (
        lambda r: (r + np.array([0.01, 0, 0, 0, 0, 0, 0]), None),
        ["row 1", "column 't'", "start at t = 0"],
    ),
    "t decreasing": (
        lambda r: (_set(r, 20, 0, r[18, 0]), None),
        ["row 21", "column 't'", "does not increase"],
    ),
    "too few rows": (lambda r: (_rows(50)[::10], None), ["only 5 data rows", "rows 1 to 5"]),
    "huge load": (lambda r: (_set(r, 11, 2, 25e3), None), ["row 12", "column 'Fy'", "20 kN"]),
    "negative load": (lambda r: (_set(r, 30, 2, -300.0), None), ["row 31", "column 'Fy'", "Fy > 0"]),
    "load pointing away": (lambda r: (r * [1, 1, -1, 1, 1, 1, 1], None), ["row 1", "column 'Fy'"]),
    "load in kN": (lambda r: (r * [1, 1, 1e-3, 1, 1, 1, 1], None), ["row 7", "column 'Fy'", "below 10 N"]),
    "angle too large": (lambda r: (_set(r, 7, 6, 120.0), None), ["row 8", "column 'IE'", "90 deg"]),
    "t beyond period": (lambda r: (r * [2, 1, 1, 1, 1, 1, 1], None), ["row 50", "column 't'", "period"]),
    "FE drift": (lambda r: (_drift(r, 4, 8.0), None), ["row 50", "column 'FE'", "not periodic"]),
    "load jump": (lambda r: (_set(r, 49, 2, 2000.0), None), ["row 50", "column 'Fy'", "not periodic"]),
    "load jump dense": (
        lambda r: (_set(_rows(400), 399, 2, 500.0), None),
        ["row 400", "column 'Fy'", "not periodic"],
    ),
    "FE drift dense": (
        lambda r: (_drift(_rows(400), 4, 1.5), None),
        ["row 400", "column 'FE'", "not periodic"],
    ),
    "bad closing row": (
        lambda r: (np.vstack([r, r[:1] + np.array([1.0, 0, 0, 0, 5, 0, 0])]), None),
        ["row 51", "column 'FE'", "closing row"],
    ),
    "overshoot": (lambda r: (_spike(r), None), ["column 'Fy'", "overshoot", "row "]),
}


def _set(rows: np.ndarray, r: int, c: int, value: float) -> np.ndarray:
    out = rows.copy()
    out[r, c] = value
    return out


def _drift(rows: np.ndarray, c: int, amount: float) -> np.ndarray:
    out = rows.copy()
    out[:, c] += amount * out[:, 0]
    return out


def _spike(rows: np.ndarray) -> np.ndarray:
    out = rows.copy()
    out[:, 2] = 20.0
    out[25, 2] = 3000.0
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_malformed_files_are_refused(tmp_path: Path, case: str) -> None:
    """Each malformed file raises InvalidProfileError naming the file, the row and the column."""
    breaker, expected = CASES[case]
    rows, header = breaker(_rows(50))
    path = _write(tmp_path / "bad.csv", rows, header or ",".join(PROFILE_COLUMNS))
    with pytest.raises(InvalidProfileError) as info:
        load_profile(path)
    message = str(info.value)
    assert str(path) in message
    for piece in expected:
        assert piece in message, f"{piece!r} not in {message!r}"
    assert isinstance(info.value, InvalidParameterError) and isinstance(info.value, ValueError)


def test_malformed_text_cells(tmp_path: Path) -> None:
    """Non-numeric cell, ragged row, no header, undecodable bytes, missing file, bad period."""
    good = (tmp_path / "ok.csv").write_text
    good("t,Fx,Fy,Fz,FE,AA,IE\n0,0,300,0,1,0,0\n0.1,0,abc,0,1,0,0\n")
    with pytest.raises(
        InvalidProfileError, match=r"row 2 \(file line 3\), column 'Fy': 'abc' is not a number"
    ):
        load_profile(tmp_path / "ok.csv")
    good("t,Fx,Fy,Fz,FE,AA,IE\n0,0,300,0,1,0,0\n0.1,0,300,0,1\n")
    with pytest.raises(InvalidProfileError, match=r"row 2 \(file line 3\): 5 cells"):
        load_profile(tmp_path / "ok.csv")
    good("# only comments\n\n")
    with pytest.raises(InvalidProfileError, match="no header"):
        load_profile(tmp_path / "ok.csv")
    good("# period_s = fast\nt,Fx,Fy,Fz,FE,AA,IE\n")
    with pytest.raises(InvalidProfileError, match="file line 1: period"):
        load_profile(tmp_path / "ok.csv")
    (tmp_path / "bin.csv").write_bytes(b"t,Fx\xff\xfe\n")
    with pytest.raises(InvalidProfileError, match="cannot read"):
        load_profile(tmp_path / "bin.csv")
    with pytest.raises(InvalidProfileError, match="neither a built-in"):
        load_profile("walking_fast")
    with pytest.raises(InvalidProfileError, match="period"):
        GaitProfile(np.arange(10) / 10, np.tile([0, 500.0, 0], (10, 1)), np.zeros((10, 3)), period=50.0)


def test_a_builtin_profile_whose_file_is_missing_says_where_it_was_looked_for(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """hipwear without the repository's assets/ (a copied package): the message names the built-in,
    the path looked at and the install that provides it, not 'neither a built-in'."""
    import hipwear.gait

    monkeypatch.setattr(hipwear.gait, "GAIT_DIR", tmp_path / "gait")
    with pytest.raises(InvalidProfileError) as info:
        load_profile("prosim")
    message = str(info.value)
    assert "built-in gait profile 'prosim' not found at" in message
    assert str(tmp_path / "gait" / "prosim.csv") in message
    assert "pip install -e ." in message
    assert "neither" not in message


def test_public_names_stay_importable_from_hipwear_gait() -> None:
    """The CSV checks live in hipwear._gait_csv; users import everything from hipwear.gait."""
    import hipwear.errors
    import hipwear.gait

    assert hipwear.gait.InvalidProfileError is hipwear.errors.InvalidProfileError
    assert issubclass(InvalidProfileError, InvalidParameterError)
    for name in hipwear.gait.__all__:
        assert hasattr(hipwear.gait, name), name
