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
