"""Linearly implicit geometry update (hipwear.wear_update; model.md W4 with the elastic response).

A synthetic periodic cycle on 33 nodes: a Hertz-like pressure cap that drifts a little over five
steps, a uniform mobility, the half-space kernel.  The checks are algebraic (the returned
pressure change solves the stated linear system and keeps the load) and limits (a tiny interval
reproduces the explicit update; cup and head volumes stay equal).  The physics benefit, a stable
and more accurate update where the explicit one digs a pit, is in
``tests/verification/test_wear_scaling.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hipwear import get_preset
from hipwear.elasticity import ElasticKernel
from hipwear.gait import load_profile
from hipwear.grid import CupGrid
from hipwear.wear import CycleWearAccumulator, HeadGrid
from hipwear.wear_update import implicit_cycle_wear

H28 = get_preset("head28")
STEPS = 5
DT = 0.2  # s
MOBILITY = 1.3e-18 * 2.0  # k_w v (R_a/h)^a in m/(Pa s): k_w = 1.3e-18 m^2/N, v (R_a/h)^a = 2 m/s


@pytest.fixture(scope="module")
def cycle() -> dict[str, Any]:
    grid = CupGrid(33, np.radians(45.0), H28.geometry.head_radius_m)
    head = HeadGrid.matching(grid)
    kernel = ElasticKernel.build(grid, H28.geometry, H28.material, "halfspace")
    rotations = load_profile("prosim").sample(STEPS)["Q"]
    pressures = []
    for k in range(STEPS):
        centre = np.array([0.05 * (k - 2), 1.0, 0.02 * k])
        centre /= np.linalg.norm(centre)
        gamma = np.arccos(np.clip(np.tensordot(centre, grid.r_hat, axes=1), -1.0, 1.0))
        pressures.append(40e6 * np.sqrt(np.clip(1.0 - (gamma / np.radians(18.0)) ** 2, 0.0, None)))
    mobilities = [np.full(grid.shape, MOBILITY) for _ in range(STEPS)]
    return {
        "grid": grid,
        "head": head,
        "kernel": kernel,
        "rotations": rotations,
        "pressures": pressures,
        "mobilities": mobilities,
    }


def _update(cycle: dict[str, Any], interval: int) -> Any:
    return implicit_cycle_wear(
        cycle["pressures"],
        cycle["mobilities"],
        cycle["rotations"],
        DT,
        interval,
        cycle["kernel"],
        cycle["grid"],
        cycle["head"],
    )


def _explicit(cycle: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    acc = CycleWearAccumulator(cycle["grid"], cycle["head"])
    for k, (p, m) in enumerate(zip(cycle["pressures"], cycle["mobilities"], strict=True)):
        acc.add_step(m * p, cycle["rotations"][k], DT)
    return acc.maps()


@pytest.mark.parametrize("interval", [100_000, 1_000_000])
def test_pressure_change_solves_the_backward_euler_system_and_keeps_the_load(
    cycle: dict[str, Any], interval: int
) -> None:
    """On the loaded nodes S: C dp + DN g dp + DN w = e . r_hat for some e, and sum A dp r_hat = 0.

    Tolerances: the conjugate-gradient tolerance is 1e-8 of the right-hand side, so 1e-6 of the
    terms' scale for the residual; the force change is 1e-9 of sum A |dp|."""
    grid = cycle["grid"]
    _, _, correction = _update(cycle, interval)
    dp = np.asarray(correction.pressure_change)
    g = sum(m * (p > 0) for p, m in zip(cycle["pressures"], cycle["mobilities"], strict=True)) * DT
    w = sum(m * p for p, m in zip(cycle["pressures"], cycle["mobilities"], strict=True)) * DT
    contact = g > 0
    assert correction.nodes == int(contact.sum()) >= 40
    assert np.all(dp[~contact] == 0.0)
    lhs = np.asarray(cycle["kernel"].deformation(dp))[contact] + interval * (g * dp + w)[contact]
    r_hat = grid.r_hat[:, contact]
    e, *_ = np.linalg.lstsq(r_hat.T, lhs, rcond=None)
    residual = lhs - r_hat.T @ e
    assert np.linalg.norm(residual) < 1e-6 * np.linalg.norm(interval * w[contact])
    area = grid.node_area
    force = np.tensordot(grid.r_hat, area * dp, axes=2)
    assert np.max(np.abs(force)) < 1e-9 * np.sum(area * np.abs(dp))


def test_a_tiny_interval_reproduces_the_explicit_update(cycle: dict[str, Any]) -> None:
    """The correction is O(DN): at DN = 1 and 2 cycles it is below 1e-4 of the peak and doubles
    with DN (to 1 %, the O(DN^2) remainder)."""
    cup_x, head_x = _explicit(cycle)
    diffs = []
    for interval in (1, 2):
        cup, head, correction = _update(cycle, interval)
        assert np.max(np.abs(cup - cup_x)) < 1e-4 * cup_x.max()
        assert np.max(np.abs(head - head_x)) < 1e-4 * head_x.max()
        assert correction.volume_ratio == pytest.approx(1.0, abs=1e-4)
        diffs.append(np.max(np.abs(cup - cup_x)))
    assert diffs[1] / diffs[0] == pytest.approx(2.0, rel=0.01)


def test_a_long_interval_flattens_the_deposit_and_keeps_cup_and_head_volumes_equal(
    cycle: dict[str, Any],
) -> None:
    """Where DN g is large against the compliance the deposit follows the flattened pressure: its
    peak falls below the explicit one, and the head still receives the cup's volume (1 %, as the
    explicit maps, test_wear.py)."""
    grid, head_grid = cycle["grid"], cycle["head"]
    cup_x, _ = _explicit(cycle)
    peaks = []
    for interval in (10_000, 100_000, 1_000_000):
        cup, head, correction = _update(cycle, interval)
        v_cup = float(np.sum(cup * grid.node_area))
        v_head = float(np.sum(head * head_grid.node_area))
        assert abs(v_head - v_cup) < 0.01 * v_cup
        assert correction.volume_ratio == pytest.approx(v_cup / float(np.sum(cup_x * grid.node_area)))
        peaks.append(cup.max())
    assert cup_x.max() > peaks[0] > peaks[1] > peaks[2] > 0.0


def test_rounding_level_pressures_at_the_contact_edge_do_not_change_the_update(cycle: dict[str, Any]) -> None:
    """Pressures below CONTACT_PRESSURE times the step's p_max (what Newton leaves at a few fluid
    nodes of a cavitation front) are no contact: the same maps and pressure change as without
    them, where counting them (the test p > 0) would move the update (docs/performance-log.md, session 20)."""
    from hipwear.wear_update import CONTACT_PRESSURE

    base = _update(cycle, 100_000)
    rng = np.random.default_rng(3)
    noisy = dict(cycle)
    noisy["pressures"] = []
    for p in cycle["pressures"]:
        q = p.copy()
        edge = np.flatnonzero((q == 0.0).ravel())
        pick = rng.choice(edge, 40, replace=False)
        q.ravel()[pick] = float(p.max()) * 1e-11  # rounding-level, far below the threshold
        noisy["pressures"].append(q)
    assert 1e-11 < CONTACT_PRESSURE
    moved = _update(noisy, 100_000)
    np.testing.assert_allclose(moved[0], base[0], rtol=0, atol=1e-12 * float(np.abs(base[0]).max()))
    np.testing.assert_allclose(moved[1], base[1], rtol=0, atol=1e-12 * float(np.abs(base[1]).max()))
    assert moved[2].nodes == base[2].nodes
    assert moved[2].volume_ratio == pytest.approx(base[2].volume_ratio, rel=1e-12)


def test_the_solves_on_two_threads_give_the_one_thread_results_bit_for_bit(
    cycle: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The four conjugate-gradient solves run two per core (hipwear._parallel.run_pair); each has
    its own padded field, so ``HIPWEAR_THREADS=1`` (all four here, in turn) gives the same bits."""
    monkeypatch.setenv("HIPWEAR_THREADS", "2")
    cup_2, head_2, corr_2 = _update(cycle, 1_000_000)
    monkeypatch.setenv("HIPWEAR_THREADS", "1")
    cup_1, head_1, corr_1 = _update(cycle, 1_000_000)
    assert corr_2.iterations == corr_1.iterations > 4
    assert np.array_equal(corr_2.pressure_change, corr_1.pressure_change)
    assert np.array_equal(cup_2, cup_1)
    assert np.array_equal(head_2, head_1)


def test_the_solves_finish_with_the_deformation_in_halves(
    cycle: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """From 257 nodes each deformation FFT is itself split in halves (hipwear._parallel.run_pair)
    inside the solves' pairs: session 36's code hung there at the first update of every 257-node
    run.  With the split lowered to this grid, the update finishes with the one-thread bits."""
    import threading

    from hipwear import elasticity

    monkeypatch.setattr(elasticity, "_SPLIT_FFT_FROM", cycle["grid"].n)
    monkeypatch.setenv("HIPWEAR_THREADS", "2")
    results: list[Any] = []
    worker = threading.Thread(target=lambda: results.append(_update(cycle, 1_000_000)), daemon=True)
    worker.start()
    worker.join(120.0)
    assert not worker.is_alive(), "the implicit update hung with the deformation in halves"
    monkeypatch.setenv("HIPWEAR_THREADS", "1")
    cup_1, head_1, corr_1 = _update(cycle, 1_000_000)
    cup_2, head_2, corr_2 = results[0]
    assert np.array_equal(corr_2.pressure_change, corr_1.pressure_change)
    assert np.array_equal(cup_2, cup_1)
    assert np.array_equal(head_2, head_1)


def test_the_circulant_preconditioner_is_t_chans_optimal_circulant() -> None:
    """On the nodes where DN g is below D_00 it inverts T. Chan's optimal circulant of the box's
    block-Toeplitz compliance T restricted to them: eigenvalues the Rayleigh quotients of T at the
    box's Fourier modes (diag(F T F^*)) plus the part's mean DN g, so positive definite; on the
    others it is Jacobi, 1 / (D_00 + DN g).  17 nodes: T is dense (16^2 x 16^2), built from the
    kernel's offsets; S is a block inside the box, a tenth of its nodes above D_00."""
    from hipwear.wear_update import _circulant_preconditioner

    grid = CupGrid(17, np.radians(45.0), H28.geometry.head_radius_m)
    kernel = ElasticKernel.build(grid, H28.geometry, H28.material, "layered")
    n, size, d00 = grid.n, grid.n - 1, kernel.self_compliance
    contact = np.zeros(grid.shape, dtype=bool)
    contact[3:14, 2:15] = True  # the box then starts at row 3, column 2
    count = int(contact.sum())
    rng = np.random.default_rng(5)
    wear = rng.uniform(0.0, 0.9, count) * d00
    heavy = rng.choice(count, count // 10, replace=False)
    wear[heavy] = rng.uniform(1.0, 50.0, heavy.size) * d00
    factory = _circulant_preconditioner(kernel, contact, wear)
    assert factory is not None
    precondition = factory()

    ii, jj = (a.ravel() for a in np.meshgrid(np.arange(size), np.arange(size), indexing="ij"))
    t = kernel.influence[ii[:, None] - ii[None, :] + n - 1, jj[:, None] - jj[None, :] + n - 1]
    modes = np.exp(2j * np.pi * (np.outer(ii, ii) + np.outer(jj, jj)) / size) / size  # unit columns
    light = np.ones(count, dtype=bool)
    light[heavy] = False
    eigen = np.real(np.einsum("ik,ij,jk->k", modes.conj(), t, modes)) + wear[light].sum() / size**2
    assert eigen.min() > 0.0
    circulant = np.real(modes @ np.diag(eigen) @ modes.conj().T)
    in_box = np.zeros((size, size), dtype=bool)
    in_box[:11, :13] = contact[3:14, 2:15]
    on_light = np.flatnonzero(in_box.ravel())[light]
    expected = 1.0 / (d00 + wear)
    r = rng.standard_normal(count)
    expected = r * expected
    expected[light] = np.linalg.inv(circulant)[np.ix_(on_light, on_light)] @ r[light]
    np.testing.assert_allclose(precondition(r), expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("interval", [100, 1_000])
def test_the_circulant_preconditioner_needs_fewer_iterations_than_jacobi_for_the_same_solution(
    cycle: dict[str, Any], monkeypatch: pytest.MonkeyPatch, interval: int
) -> None:
    """Where DN g is below D_00 (here 0.02-0.2 D_00): the same pressure change (to the
    conjugate-gradient tolerance) in fewer iterations than with Jacobi alone.  S, the loaded cap,
    is a twentieth of the grid here; the whole interior in a late wear update (13-17 iterations
    per solve there, against 40-63 with Jacobi: the function's docstring)."""
    from hipwear import wear_update

    _, _, circulant = _update(cycle, interval)
    monkeypatch.setattr(wear_update, "_circulant_preconditioner", lambda *args: None)
    _, _, jacobi = _update(cycle, interval)
    assert circulant.iterations < 0.7 * jacobi.iterations
    dp_c, dp_j = np.asarray(circulant.pressure_change), np.asarray(jacobi.pressure_change)
    assert np.max(np.abs(dp_c - dp_j)) < 1e-6 * np.max(np.abs(dp_j))


def test_no_circulant_where_dn_g_dominates_or_the_nodes_do_not_fit_its_box(cycle: dict[str, Any]) -> None:
    """Jacobi alone (None) where no node's DN g is below D_00, or where those nodes lie on two
    opposite edges (the box is n - 1 nodes wide)."""
    from hipwear.wear_update import _circulant_preconditioner

    kernel = cycle["kernel"]
    n, d00 = cycle["grid"].n, kernel.self_compliance
    contact = np.zeros((n, n), dtype=bool)
    contact[0, 5] = contact[n - 1, 5] = True
    assert _circulant_preconditioner(kernel, contact, np.zeros(2)) is None
    assert _circulant_preconditioner(kernel, contact, np.array([0.0, 2.0 * d00])) is not None
    assert _circulant_preconditioner(kernel, contact, np.array([3.0 * d00, 2.0 * d00])) is None


def test_conjugate_gradients_that_cannot_converge_raise_a_named_error() -> None:
    """A matrix that is not positive definite (or a non-finite product) stops the solve with a
    ConvergenceError naming the implicit update, never a silent wrong pressure change."""
    from hipwear.errors import ConvergenceError
    from hipwear.wear_update import _pcg

    rhs = np.ones(5)
    x, iterations = _pcg(lambda v: 2.0 * v, rhs, lambda r: r)
    assert iterations == 1 and np.allclose(x, 0.5)
    with pytest.raises(ConvergenceError, match="implicit wear update: conjugate gradients did not converge"):
        _pcg(lambda v: -v, rhs, lambda r: r)
    with pytest.raises(ConvergenceError, match="implicit wear update"):
        _pcg(lambda v: np.full_like(v, np.nan), rhs, lambda r: r)
