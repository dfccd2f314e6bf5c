"""Transient gait-cycle driver (issue 3): periodicity, load balance, diagnostics, pure squeeze.

Fast settings: Head 28, ProSim, 33 nodes, 20 steps (Dt = 0.05 s), layered kernel, 45 deg cup,
floor on.  The 65-node figures are in tests/verification/test_transient_cycle.py (slow).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from hipwear.cycle_records import state_defect
from hipwear.ehl import SteadyProblem, SteadyResult
from hipwear.errors import ConvergenceError, InvalidParameterError
from hipwear.gait import GaitProfile, load_profile
from hipwear.grid import CupGrid
from hipwear.presets import get_preset
from hipwear.reference import rigid_squeeze_force, squeeze_eccentricity_history
from hipwear.transient import (
    CycleRecord,
    CycleResult,
    CycleSolver,
    corrected_guess,
    periodicity_change,
    prescribed_state,
    solve_transient_step,
    swing_start,
)

GRID = 33
STEPS = 20
JSON_LISTS = ("t", "h_min_nm", "h_central_nm", "p_max_MPa", "load_error", "eccentricity_um")


def _params(grid: int = GRID, preset: str = "head28"):  # type: ignore[no-untyped-def]
    params = get_preset(preset)
    params.numerics.grid = grid
    return params


@pytest.fixture(scope="module")
def streamed() -> list[tuple[int, int, float]]:
    return []


@pytest.fixture(scope="module")
def cycle(streamed: list[tuple[int, int, float]]) -> tuple[CycleSolver, CycleResult]:
    def callback(step: int, cycle_index: int, result: object) -> None:
        streamed.append((step, cycle_index, result.h_central_m))  # type: ignore[attr-defined]

    solver = CycleSolver(_params(), load_profile("prosim"), STEPS, callback=callback)
    return solver, solver.run()


def test_cold_start_is_periodic_within_three_cycles(cycle: tuple[CycleSolver, CycleResult]) -> None:
    """model.md 11 item 4 expects 2-3 cycles cold.  The first cycle starts from the steady
    solution (no start state, no step-wise comparison); a later one is periodic by the step-wise
    rule or by reproducing its own start (module docstring of hipwear.transient)."""
    _, result = cycle
    assert result.periodic
    assert result.cycles_to_periodic <= 3
    assert math.isnan(result.cycles[0].change) and math.isnan(result.cycles[0].state_defect)
    assert min(result.last.change, result.last.state_defect) < 0.01


@pytest.mark.parametrize(("grid", "steps"), [(33, 10), (33, 20)])
def test_a_cycle_that_reproduces_its_start_is_repeated_by_the_next(grid: int, steps: int) -> None:
    """The state rule predicts periodicity: one more cycle from the accepted one changes h_min and
    h_c step-wise by less than the tolerance, though the accepted cycle may differ from the one
    before by far more (its start-up transient).  Measured: 33 nodes, 10 steps: accepted cycle 1
    with change 0.85 and state defect 0.0084, the next cycle 0.0047 from it; 65 nodes, 100 steps:
    1.08, 0.0092 and 0.0038."""
    solver = CycleSolver(_params(grid), load_profile("prosim"), steps)
    result = solver.run()
    assert result.periodic and result.last.state_defect < solver.periodic_tolerance
    more = solver.advance_cycle(result.steps[-1], result.steps)
    record = CycleRecord.from_steps(result.last.index + 1, solver.times, more)
    assert periodicity_change(result.last, record, solver.floor_m) < solver.periodic_tolerance
    assert state_defect(result.steps[-1], more[-1]) < result.last.state_defect


def test_swing_start_is_the_first_step_of_the_longest_light_stretch() -> None:
    loads = load_profile("prosim").sample(100, "exact")["F"]
    assert swing_start(np.linalg.norm(loads, axis=1)) == 62  # 300 N from step 62 to step 0
    assert swing_start([5.0, 1.0, 1.0, 4.0, 1.0, 1.0, 1.0, 3.0]) == 4
    assert swing_start([1.0, 1.0, 5.0, 6.0, 1.0]) == 4  # the run wraps past the cycle's end
    assert swing_start([2.0, 2.0, 2.0]) == 0
    solver = CycleSolver(_params(), load_profile("prosim"), STEPS)
    assert solver.warm_start_step == 13  # 20 steps: 300 N from step 13
    assert CycleSolver(_params(), load_profile("prosim"), STEPS, warm_start_step=0).warm_start_step == 0


def test_a_march_from_another_step_of_a_periodic_cycle_repeats_it(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    """``advance_cycle(start=s)`` from step s - 1 of the periodic cycle marches s, ..., n - 1, 0,
    ..., s - 1, returns the steps in step order, and gives the same cycle: the periodic solution
    does not depend on the phase the march starts from (within the periodicity tolerance)."""
    solver, result = cycle
    begin = solver.warm_start_step
    order: list[int] = []
    saved = solver.callback
    solver.callback = lambda k, c, res: order.append(k)
    try:
        steps = solver.advance_cycle(result.steps[begin - 1], result.steps, start=begin)
    finally:
        solver.callback = saved
    assert order == [(begin + q) % STEPS for q in range(STEPS)]
    record = CycleRecord.from_steps(result.last.index + 1, solver.times, steps)
    assert periodicity_change(result.last, record, solver.floor_m) < solver.periodic_tolerance
    np.testing.assert_allclose(record.h_central_m, result.last.h_central_m, rtol=1e-2)
    with pytest.raises(InvalidParameterError, match="start"):
        solver.advance_cycle(result.steps[-1], result.steps, start=STEPS)


def test_every_step_is_load_balanced_in_3d(cycle: tuple[CycleSolver, CycleResult]) -> None:
    """|F - F_p|/|F| <= 1e-3 at every step of every cycle (the step tolerance is 1e-4)."""
    _, result = cycle
    for record in result.cycles:
        assert record.load_error.max() <= 1e-3
    # the fluid force of each converged step is the profile's load vector
    for step, load in zip(result.steps, load_profile("prosim").sample(STEPS)["F"], strict=True):
        force = (step.pressure * step.grid.node_area * step.grid.r_hat).sum(axis=(1, 2))
        np.testing.assert_allclose(force, load, atol=1e-3 * np.linalg.norm(load))


def test_films_respect_the_floor_and_steps_are_converged(cycle: tuple[CycleSolver, CycleResult]) -> None:
    """h_min sits on the 20 nm floor at every step on 33 nodes (the side lobes), h_c stays above it;
    measured h_c 24.6-44.0 nm, p_max up to 44.2 MPa."""
    _, result = cycle
    last = result.last
    assert np.all(last.h_min_m >= 20e-9 * (1 - 1e-5))
    assert np.all(last.h_central_m > last.h_min_m * (1 - 1e-9))
    assert 20e-9 < last.h_central_m.min() and last.h_central_m.max() < 60e-9
    assert 30e6 < last.p_max_pa.max() < 60e6
    assert all(s.converged for s in result.steps)
    assert np.all(last.iterations >= 1)


def test_the_kept_steps_hold_no_deformation_and_the_documented_formula_gives_it_again(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    """The kept steps' deformation is None (memory, session 34); the film of a step is its rigid
    gap plus ``problem.deformation(p / p_scale) * clearance`` (unworn: no extra film)."""
    solver, result = cycle
    assert all(step.deformation is None for step in result.steps)
    prob = solver.problem
    for step in result.steps[::17]:
        delta = prob.deformation(step.pressure / prob.p_scale) * prob.clearance
        rigid = prob.rigid_film(step.eccentricity_m / prob.clearance) * prob.clearance
        np.testing.assert_allclose(step.film, rigid + delta, rtol=0, atol=1e-6 * float(step.film.max()))
        assert float(np.abs(delta).max()) > 10 * step.h_min_m  # a real deformation, not zeros


def test_time_averaged_maps_carry_the_mean_load(cycle: tuple[CycleSolver, CycleResult]) -> None:
    """The load balance is linear in p, so the time-averaged pressure carries the time-averaged load;
    the central section is theta = 90 deg, phi from 45 to 225 deg (model.md 1.3)."""
    solver, result = cycle
    last = result.last
    grid = solver.grid
    force = (last.mean_pressure_pa * grid.node_area * grid.r_hat).sum(axis=(1, 2))
    mean_load = solver.loads.mean(axis=0)
    np.testing.assert_allclose(force, mean_load, atol=1e-3 * np.linalg.norm(mean_load))
    assert last.section_phi_deg[0] == pytest.approx(45.0) and last.section_phi_deg[-1] == pytest.approx(225.0)
    i = grid.central_section()
    np.testing.assert_array_equal(last.section_pressure_pa, last.mean_pressure_pa[i])
    np.testing.assert_array_equal(last.section_film_m, last.mean_film_m[i])
    assert last.section_pressure_pa.argmax() not in (0, grid.n - 1)


def test_json_dict_contract(cycle: tuple[CycleSolver, CycleResult]) -> None:
    _, result = cycle
    data = result.to_json_dict()
    for key in JSON_LISTS:
        assert len(data[key]) == STEPS, key
    assert all(len(e) == 3 for e in data["eccentricity_um"])
    assert data["cycles_to_periodic"] == result.cycles_to_periodic
    assert data["mean_h_central_nm"] == pytest.approx(float(np.mean(data["h_central_nm"])))
    assert data["t"][0] == 0.0 and data["t"][1] == pytest.approx(0.05)
    assert data["seconds"] > 0 and data["grid"] == GRID and data["profile"] == "prosim"


def test_callback_streams_every_step(
    cycle: tuple[CycleSolver, CycleResult], streamed: list[tuple[int, int, float]]
) -> None:
    """Every solved step reaches the callback, in march order; the periodic cycle holds, step by
    step, the last one streamed (its last pass may stop early: the rolling window)."""
    _, result = cycle
    cycles = result.cycles_to_periodic
    assert STEPS * (cycles - 1) < len(streamed) <= STEPS * cycles
    assert [s[:2] for s in streamed[:STEPS]] == [(k, 0) for k in range(STEPS)]
    latest = {k: h for k, _, h in streamed}
    assert [latest[k] for k in range(STEPS)] == pytest.approx(result.last.h_central_m.tolist())


def test_warm_restart_from_a_periodic_cycle(cycle: tuple[CycleSolver, CycleResult]) -> None:
    """From the periodic steps one cycle suffices (it reproduces its start, the periodic state),
    in ~1 Newton iteration per step."""
    solver, result = cycle
    again = solver.run(initial=result.steps)
    assert again.periodic and again.cycles_to_periodic == 1
    assert again.last.state_defect < 0.01
    np.testing.assert_allclose(again.last.h_central_m, result.last.h_central_m, rtol=0.01)
    assert again.last.iterations.mean() <= 3


def test_corrected_guess_moves_the_warm_start_by_the_change_of_the_step_before(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    _, result = cycle
    before, guess = result.steps[4], result.steps[5]
    assert corrected_guess(guess, before, before) is guess
    coarse = replace(guess, grid=guess.grid.coarsen(), pressure=guess.pressure[::2, ::2])
    assert corrected_guess(coarse, before, replace(before, pressure=2.0 * before.pressure)) is coarse
    shift = np.array([1e-9, -2e-9, 3e-9])
    solved = replace(
        before, pressure=1.1 * before.pressure - 1e6, eccentricity_m=before.eccentricity_m + shift
    )
    out = corrected_guess(guess, before, solved)
    change = 0.1 * before.pressure - 1e6
    fluid = (guess.pressure > 0) | (change > 1e-3 * guess.pressure.max())
    expected = np.where(fluid, np.maximum(guess.pressure + change, 0.0), 0.0)
    expected[[0, -1], :] = 0.0
    expected[:, [0, -1]] = 0.0
    np.testing.assert_allclose(out.pressure, expected, rtol=1e-12, atol=0.0)
    assert out.pressure.min() >= 0.0 and (out.pressure < guess.pressure).any()
    # a cavitated node of the guess turns fluid only for a change above 1e-3 of its p_max
    i, j = np.argwhere(guess.pressure[1:-1, 1:-1] == 0.0)[0] + 1
    bump = np.zeros_like(before.pressure)
    for size, fluid_after in ((1e-4, False), (1e-2, True)):
        bump[i, j] = size * guess.pressure.max()
        moved = corrected_guess(guess, before, replace(before, pressure=before.pressure + bump))
        assert bool(moved.pressure[i, j] > 0.0) == fluid_after
    np.testing.assert_allclose(out.eccentricity_m, guess.eccentricity_m + shift, rtol=1e-12)


def _wear_cap(grid: CupGrid) -> np.ndarray:
    """A 30 nm wear-like cap (m) in the stance contact: 0 at 25 deg from +y, 30 nm on the axis."""
    along = np.tensordot(np.array([0.0, 1.0, 0.0]), grid.r_hat, axes=1)
    edge = math.cos(math.radians(25.0))
    return 30e-9 * np.clip((along - edge) / (1.0 - edge), 0.0, None)


def test_after_a_geometry_change_the_corrected_warm_starts_save_newton_iterations(
    cycle: tuple[CycleSolver, CycleResult], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A 30 nm wear-like cap in the stance contact, the old periodic cycle as warm starts: the
    corrected guesses (module docstring of hipwear.transient) reach the same films, to the
    Newton tolerance, in fewer iterations (measured: 48 against 67 in the first cycle)."""
    import hipwear.transient as transient

    built, result = cycle
    gap = _wear_cap(built.grid)

    def first_cycle() -> tuple[int, CycleRecord]:
        solver = CycleSolver(
            _params(), load_profile("prosim"), STEPS, kernel=built.problem.kernel, gap=lambda t: gap
        )
        out = solver.run(initial=result.steps, reference=result.last)
        return int(out.cycles[0].iterations.sum()), out.last

    corrected, last = first_cycle()
    monkeypatch.setattr(transient, "corrected_guess", lambda guess, before, solved: guess)
    plain, plain_last = first_cycle()
    assert corrected < plain
    np.testing.assert_allclose(last.h_central_m, plain_last.h_central_m, rtol=1e-5)
    np.testing.assert_allclose(last.p_max_pa, plain_last.p_max_pa, rtol=1e-5)


def test_the_settling_cycle_after_a_geometry_change_is_solved_to_the_settling_tolerance(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    """``new_geometry=True``: the first cycle's steps stop at the looser settling tolerance, the
    later cycles at the step tolerance, and the periodic cycle is the one found without it."""
    built, result = cycle
    gap = _wear_cap(built.grid)

    def run(new_geometry: bool) -> tuple[CycleResult, list[tuple[int, float]]]:
        seen: list[tuple[int, float]] = []
        solver = CycleSolver(
            _params(),
            load_profile("prosim"),
            STEPS,
            kernel=built.problem.kernel,
            gap=lambda t: gap,
            settling_tolerance=1e-4,
            callback=lambda k, c, res: seen.append((c, res.residual_reduction)),
        )
        out = solver.run(initial=result.steps, reference=result.last, new_geometry=new_geometry)
        assert solver.problem.params.numerics.tolerance == pytest.approx(1e-6)  # restored after the run
        return out, seen

    settled, seen = run(True)
    plain, seen_plain = run(False)
    assert len(settled.cycles) >= 2  # the 30 nm cap is not a change one cycle absorbs
    first = np.array([r for c, r in seen if c == 0])
    later = np.array([r for c, r in seen if c > 0])
    assert np.all(first <= 1e-4) and np.any(first > 1e-6)
    assert np.all(later <= 1e-6)
    assert all(r <= 1e-6 for _, r in seen_plain)
    np.testing.assert_allclose(settled.last.h_central_m, plain.last.h_central_m, rtol=1e-3)
    np.testing.assert_allclose(settled.last.p_max_pa, plain.last.p_max_pa, rtol=1e-3)


def test_a_start_film_replaces_the_film_the_first_cycle_starts_from(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    """``start_film`` is the squeeze term's previous film of the march's first step and the start
    the first cycle's state defect is measured against: the periodic cycle's own film there
    repeats the plain warm restart exactly; a film 1.5 times as thick is a start the cycle does
    not reproduce (defect about 1/3), so a second cycle is needed."""
    solver, result = cycle
    begin = solver.warm_start_step
    own = np.asarray(result.steps[begin - 1].film)
    plain = solver.run(initial=result.steps)
    same = solver.run(initial=result.steps, start_film=own)
    np.testing.assert_array_equal(same.last.h_central_m, plain.last.h_central_m)
    assert same.last.state_defect == plain.last.state_defect
    thick = solver.run(initial=result.steps, start_film=1.5 * own)
    assert thick.cycles[0].state_defect == pytest.approx(1.0 / 3.0, abs=0.05)
    assert len(thick.cycles) >= 2 and thick.periodic
    np.testing.assert_allclose(thick.last.h_central_m, plain.last.h_central_m, rtol=0.01)


def test_after_a_cycle_that_is_not_periodic_the_first_window_that_reproduces_its_start_is_accepted(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    """Rolling window (module docstring): after a cycle that is not periodic (a start film 10 %
    too thick: state defect 1/11), the march goes on step by step and the last n_steps steps are accepted as
    soon as they end within the tolerance of the state they started from, the film of the same
    step one pass before.  The accepted cycle is this pass's steps up to there and the last
    pass's after them, its state defect that window's, no earlier window qualified, and it is the
    periodic cycle to within the tolerance."""
    solver, result = cycle
    begin = solver.warm_start_step
    own = np.asarray(result.steps[begin - 1].film)
    passes: dict[int, list[tuple[int, object]]] = {}

    def record(step: int, cycle_index: int, step_result: object) -> None:
        passes.setdefault(cycle_index, []).append((step, step_result))

    rolled = CycleSolver(_params(), load_profile("prosim"), STEPS, callback=record)
    thick = rolled.run(initial=result.steps, start_film=1.1 * own)
    assert thick.cycles[0].state_defect == pytest.approx(1.0 / 11.0, abs=0.01)
    assert thick.periodic and len(thick.cycles) == len(passes) == 2
    first = dict(passes[0])
    second = passes[1]
    assert len(first) == STEPS and 1 <= len(second) < STEPS  # the second pass stopped early
    assert [k for k, _ in second] == [(begin + j) % STEPS for j in range(len(second))]
    newer = dict(second)
    for k in range(STEPS):
        assert thick.steps[k] is newer.get(k, first[k])
    k_end = second[-1][0]
    tol = rolled.periodic_tolerance
    assert thick.last.state_defect == state_defect(first[k_end], newer[k_end])  # type: ignore[arg-type]
    assert thick.last.state_defect < tol
    for k, step_result in second[:-1]:
        assert state_defect(first[k], step_result) >= tol  # type: ignore[arg-type]
    np.testing.assert_allclose(thick.last.h_central_m, result.last.h_central_m, rtol=0.02)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"start_film": np.ones((GRID, GRID))}, "start_film needs initial"),
        ({"start_film": np.ones((GRID, GRID - 1)), "initial": True}, "positive finite film of shape"),
        ({"start_film": np.zeros((GRID, GRID)), "initial": True}, "positive finite film of shape"),
    ],
)
def test_a_bad_start_film_is_refused(
    cycle: tuple[CycleSolver, CycleResult], kwargs: dict[str, object], match: str
) -> None:
    solver, result = cycle
    kwargs = dict(kwargs)  # the parametrised dict is shared: leave it as it was
    if kwargs.pop("initial", False):
        kwargs["initial"] = result.steps
    with pytest.raises(InvalidParameterError, match=match):
        solver.run(**kwargs)  # type: ignore[arg-type]


def test_new_geometry_needs_the_other_geometrys_cycle() -> None:
    solver = CycleSolver(_params(), load_profile("prosim"), STEPS)
    with pytest.raises(InvalidParameterError, match="new_geometry needs initial"):
        solver.run(new_geometry=True)


def test_a_failed_step_is_retried_as_two_half_steps(
    cycle: tuple[CycleSolver, CycleResult], monkeypatch: pytest.MonkeyPatch
) -> None:
    import hipwear.transient as transient

    solver, result = cycle
    real = transient.solve_transient_step
    time_steps: list[float] = []

    def flaky(problem, previous, load, omega, time_step, initial=None, fallback=None):  # type: ignore[no-untyped-def]
        time_steps.append(time_step)
        if len(time_steps) == 4:  # step 3 fails once at the full step
            raise ConvergenceError("injected failure")
        return real(problem, previous, load, omega, time_step, initial=initial, fallback=fallback)

    monkeypatch.setattr(transient, "solve_transient_step", flaky)
    steps = solver.advance_cycle(result.steps[-1], result.steps)
    dt = solver.time_step
    assert time_steps[3:6] == pytest.approx([dt, dt / 2, dt / 2])
    assert len(steps) == STEPS
    np.testing.assert_allclose([s.h_central_m for s in steps], result.last.h_central_m, rtol=0.01)
    assert steps[3].iterations >= 2, "both half steps are counted"


def test_a_cold_cycle_starts_each_step_from_the_last_two_extrapolated(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """No earlier cycle: from step 3 on, Newton starts from step k-1 moved by its change from step
    k-2 (corrected_guess applied to step k-1) with step k-1 as the fallback; steps 1 and 2 (after
    the steady step 0) start from the previous step.  Warm cycles keep their own warm starts."""
    import hipwear.transient as transient

    real = transient.solve_transient_step
    calls: list[tuple[object, object, object]] = []

    def spy(problem, previous, load, omega, time_step, initial=None, fallback=None):  # type: ignore[no-untyped-def]
        calls.append((previous, initial, fallback))
        return real(problem, previous, load, omega, time_step, initial=initial, fallback=fallback)

    monkeypatch.setattr(transient, "solve_transient_step", spy)
    solver = CycleSolver(_params(), load_profile("prosim"), STEPS)
    first = solver.steady_start()
    steps = solver.advance_cycle(first, None, first=first)
    assert len(calls) == STEPS - 1
    for k, (previous, initial, fallback) in enumerate(calls, start=1):
        assert previous is steps[k - 1]
        if k < 3:
            assert initial is None and fallback is None
            continue
        assert fallback is steps[k - 1]
        expected = corrected_guess(steps[k - 1], steps[k - 2], steps[k - 1])
        np.testing.assert_array_equal(initial.pressure, expected.pressure)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(initial.eccentricity_m, expected.eccentricity_m)  # type: ignore[attr-defined]
    calls.clear()
    solver.advance_cycle(steps[-1], steps)
    assert all(fallback is None and initial is not None for _, initial, fallback in calls)


def test_newton_falls_back_on_the_second_start_before_the_continuation(
    cycle: tuple[CycleSolver, CycleResult], caplog: pytest.LogCaptureFixture
) -> None:
    """Where Newton fails from the first start (here a pressure a thousand times too high, from
    which it stalls), ``solve_steady`` tries ``fallback`` and converges from it without the
    continuation, to the solution the fallback alone gives."""
    import logging

    from hipwear.ehl import solve_steady

    solver, result = cycle
    problem = solver.problem
    k = 5
    good = result.steps[k]
    solver._set_gap(solver.times[k])
    problem.set_operating_point(solver.profile.load(solver.times[k]), _omega(solver, k), solver.time_step)
    problem.film_old = np.asarray(result.steps[k - 1].film) / problem.clearance
    bad = replace(good, pressure=np.asarray(good.pressure) * 1e3)
    saved = problem.params.numerics.max_iterations, problem.memory_key
    problem.params.numerics.max_iterations = 15
    problem.memory_key = None  # nothing stored is used or replaced (the fixture's cycle keeps its memory)
    try:
        with caplog.at_level(logging.INFO, logger="hipwear.ehl"):
            out = solve_steady(problem.params, problem=problem, initial=bad, fallback=good)
        alone = solve_steady(problem.params, problem=problem, initial=good)
    finally:
        problem.params.numerics.max_iterations, problem.memory_key = saved
    assert "Newton from the fallback start" in caplog.text and "continuation" not in caplog.text
    assert out.converged
    scale = float(np.max(alone.pressure))
    np.testing.assert_allclose(out.pressure, alone.pressure, rtol=0, atol=1e-6 * scale)


def _omega(solver: CycleSolver, k: int) -> np.ndarray:
    return np.asarray(solver.profile.angular_velocity(solver.times[k], solver.kinematics))


def test_not_periodic_raises_with_the_cycles_computed(cycle: tuple[CycleSolver, CycleResult]) -> None:
    built, result = cycle
    solver = CycleSolver(
        _params(),
        load_profile("prosim"),
        STEPS,
        max_cycles=2,
        periodic_tolerance=1e-12,
        kernel=built.problem.kernel,
    )
    with pytest.raises(ConvergenceError, match="not periodic after 2 cycles") as info:
        solver.run(initial=result.steps)
    partial = info.value.result
    assert isinstance(partial, CycleResult) and not partial.periodic
    assert len(partial.cycles) == 2


def _nudged(steps: tuple[SteadyResult, ...]) -> list[SteadyResult]:
    """Return ``steps`` with their pressures raised by 1e-4: warm starts from which every step iterates."""
    return [replace(step, pressure=step.pressure * (1.0 + 1e-4)) for step in steps]


def test_the_next_cycle_reuses_the_stored_preconditioners(cycle: tuple[CycleSolver, CycleResult]) -> None:
    """SolveMemory: a cycle repeated from the same warm starts uses, at every step, the
    factorisation that step stored the cycle before (none is rebuilt), and its films equal those
    of a cycle that builds all of them afresh, to the Newton tolerance.  (The first cycle after
    ``run`` may drop and rebuild a few: those stored at an earlier iterate needed more than
    ``_STORED_REBUILD`` GMRES iterations.)  The repeats start from the periodic pressures
    raised by 1e-4, so that every step iterates: a warm start that already meets the tolerance
    (the periodic cycle's own) is accepted as it is and builds nothing."""
    solver, result = cycle
    guesses = _nudged(result.steps)
    solver.run(initial=guesses)
    solver.advance_cycle(result.steps[-1], guesses)
    stored = {k: solver.memory.preconditioner(k) for k in range(STEPS)}
    assert all(p is not None for p in stored.values())
    assert 0 < solver.memory.nbytes <= solver.memory.budget_bytes
    assert solver.memory.nbytes == sum(p.nbytes for p in stored.values())  # type: ignore[union-attr]
    reused = solver.advance_cycle(result.steps[-1], guesses)
    assert all(solver.memory.preconditioner(k) is stored[k] for k in range(STEPS)), "nothing rebuilt"
    solver.memory.clear()
    assert len(solver.memory) == 0 and solver.memory.nbytes == 0
    fresh = solver.advance_cycle(result.steps[-1], guesses)
    assert all(solver.memory.preconditioner(k) is not stored[k] for k in range(STEPS))
    np.testing.assert_allclose([s.h_central_m for s in reused], [s.h_central_m for s in fresh], rtol=1e-5)
    np.testing.assert_allclose([s.p_max_pa for s in reused], [s.p_max_pa for s in fresh], rtol=1e-5)


def test_run_starts_with_an_empty_memory_and_the_budget_bounds_it(
    cycle: tuple[CycleSolver, CycleResult],
) -> None:
    """Every run() starts from nothing stored (the wear gap may have changed: a resumed run must
    repeat an uninterrupted one); a zero budget keeps nothing; a small one keeps only what fits.
    (Warm starts nudged off the periodic cycle, as in the test above, so that every step iterates.)"""
    built, result = cycle
    guesses = _nudged(result.steps)
    solver = CycleSolver(_params(), load_profile("prosim"), STEPS, kernel=built.problem.kernel)
    solver.advance_cycle(result.steps[-1], guesses)
    before = [solver.memory.preconditioner(k) for k in range(STEPS)]
    assert all(p is not None for p in before), "a cycle from nothing stored stores every step"
    solver.run(initial=guesses)
    after = [p for k in range(STEPS) if (p := solver.memory.preconditioner(k)) is not None]
    assert after and not any(a is b for a in after for b in before), "run() began with nothing stored"
    sizes = [p.nbytes for p in after]
    for budget_mb, expected in ((0.0, 0), (1.5 * max(sizes) / 1e6, 1)):
        small = CycleSolver(
            _params(), load_profile("prosim"), STEPS, kernel=built.problem.kernel, memory_budget_mb=budget_mb
        )
        small.advance_cycle(result.steps[-1], guesses)
        assert 0 <= small.memory.nbytes <= small.memory.budget_bytes
        assert expected <= len(small.memory) <= (0 if budget_mb == 0 else 2)
    with pytest.raises(InvalidParameterError, match="budget_mb"):
        CycleSolver(_params(), load_profile("prosim"), STEPS, memory_budget_mb=-1.0)


def test_a_memory_without_a_budget_stores_nothing_and_never_asks_the_size() -> None:
    """Above the grid limit the memory's budget is 0: a build is not stored, and its size (which
    SuperLU computes by building L and U, 5 ms at 257 nodes) is not asked (session 34)."""
    from hipwear.preconditioners import SolveMemory

    class Unsized:
        @property
        def nbytes(self) -> int:
            raise AssertionError("size asked")

    empty = SolveMemory(0.0)
    empty.store_preconditioner(3, Unsized())  # type: ignore[arg-type]
    assert empty.preconditioner(3) is None and len(empty) == 0 and empty.nbytes == 0
    with pytest.raises(AssertionError, match="size asked"):  # with a budget the size decides
        SolveMemory(1.0).store_preconditioner(3, Unsized())  # type: ignore[arg-type]


def test_the_default_memory_is_off_above_the_grid_limit(
    cycle: tuple[CycleSolver, CycleResult], monkeypatch: pytest.MonkeyPatch
) -> None:
    """MEMORY_BUDGET_MB up to MEMORY_GRID_LIMIT (129) nodes, nothing above unless a budget is given."""
    import hipwear.transient as transient
    from hipwear.ehl import MEMORY_BUDGET_MB, MEMORY_GRID_LIMIT

    assert MEMORY_GRID_LIMIT == 129
    kernel = cycle[0].problem.kernel
    assert cycle[0].memory.budget_bytes == int(MEMORY_BUDGET_MB * 1e6)
    monkeypatch.setattr(transient, "MEMORY_GRID_LIMIT", GRID - 1)
    assert CycleSolver(_params(), load_profile("prosim"), STEPS, kernel=kernel).memory.budget_bytes == 0
    asked = CycleSolver(_params(), load_profile("prosim"), STEPS, kernel=kernel, memory_budget_mb=10.0)
    assert asked.memory.budget_bytes == 10_000_000


def test_the_coarse_cycle_of_a_cold_start_keeps_at_most_the_coarse_budget(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A 257-node cold start's peak is its 129-node coarse cycle: that cycle keeps at most
    COARSE_MEMORY_BUDGET_MB (768 MB; 1.52 against 1.91 GB peak with 1536 MB)."""
    import hipwear.transient as transient

    budgets: list[tuple[int, int]] = []

    def record(self: CycleSolver, *args: object, **kwargs: object) -> str:
        budgets.append((self.grid.n, self.memory.budget_bytes))
        return "coarse cycle"

    monkeypatch.setattr(transient.CycleSolver, "run", record)
    fine = CycleSolver(_params(129), load_profile("prosim"), STEPS)
    assert fine.memory.budget_bytes == int(transient.MEMORY_BUDGET_MB * 1e6)
    assert fine._coarse_cycle() == "coarse cycle"
    assert budgets == [(65, int(transient.COARSE_MEMORY_BUDGET_MB * 1e6))]
    assert transient.COARSE_MEMORY_BUDGET_MB < transient.MEMORY_BUDGET_MB


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_steps": 7}, "n_steps"),
        ({"n_steps": 20.0}, "n_steps"),
        ({"max_cycles": 1}, "max_cycles"),
        ({"periodic_tolerance": 0.0}, "periodic_tolerance"),
        ({"kinematics": "euler"}, "kinematics"),
        ({"settling_tolerance": 0.0}, "settling_tolerance"),
        ({"settling_tolerance": 1.5}, "settling_tolerance"),
        ({"settling_tolerance": math.nan}, "settling_tolerance"),
        ({"warm_start_step": 20}, "warm_start_step"),
        ({"warm_start_step": -1}, "warm_start_step"),
    ],
)
def test_bad_arguments_are_refused(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"n_steps": 20} | kwargs
    with pytest.raises(InvalidParameterError, match=match):
        CycleSolver(_params(), load_profile("prosim"), **args)  # type: ignore[arg-type]


def _record(h_min_nm: list[float], h_c_nm: list[float]) -> CycleRecord:
    n = len(h_min_nm)
    z = np.zeros(n)
    return CycleRecord(
        0, z, np.array(h_min_nm) * 1e-9, np.array(h_c_nm) * 1e-9, z, np.zeros((n, 3)), z, z,
        np.zeros(n, dtype=np.int64), z, np.zeros((3, 3)), np.zeros((3, 3)), z, z, z,
    )  # fmt: skip


def test_periodicity_rule_uses_the_central_film_where_h_min_is_on_the_floor() -> None:
    floor = 20e-9
    a = _record([20.0, 25.0], [30.0, 40.0])
    b = _record([20.0, 25.1], [33.0, 40.0])
    # step 0: h_min pinned at the floor in both cycles -> the 10 % change of h_c counts
    assert periodicity_change(a, b, floor) == pytest.approx(0.1)
    # no floor: only h_min counts (0.4 % at step 1)
    assert periodicity_change(a, b, None) == pytest.approx(0.1 / 25.0)
    # h_c is not consulted where h_min is off the floor
    c = _record([20.0, 25.0], [30.0, 50.0])
    assert periodicity_change(a, c, floor) == pytest.approx(0.0)


# ------------------------------------------------------------------------------ pure squeeze

SQUEEZE_LOAD = 5.0  # N: rigid limit, the deformation is ~1e-3 of the film (asserted)
SQUEEZE_EPS0 = 0.5
SQUEEZE_DT = 0.01  # s
SQUEEZE_STEPS = 40  # eps 0.5 -> 0.89


def _pure_squeeze(grid: int, dt: float, steps: int) -> tuple[SteadyProblem, np.ndarray, list[float]]:
    """March SteadyProblem + solve_steady under a constant load, omega = 0, from P = 0 at eps0.

    beta = 0 so the domain is the hemisphere around the load (model.md 10.5); e_y(t) (m) per step.
    """
    params = _params(grid)
    params.geometry.inclination = 0.0
    load, omega = np.array([0.0, SQUEEZE_LOAD, 0.0]), np.zeros(3)
    problem = SteadyProblem(params, load, omega, time_step=dt)
    state = prescribed_state(problem, [0.0, SQUEEZE_EPS0 * problem.clearance, 0.0])
    ecc = [state.eccentricity_m[1]]
    ratios = []
    for _ in range(steps):
        state = solve_transient_step(problem, state, load, omega, dt)
        assert state.converged and state.load_error <= 1e-3
        assert abs(state.eccentricity_m[0]) + abs(state.eccentricity_m[2]) < 1e-4 * state.eccentricity_m[1]
        ecc.append(state.eccentricity_m[1])
        ratios.append(float(np.abs(state.deformation).max() / state.h_min_m))
    return problem, np.array(ecc), ratios


def test_pure_squeeze_follows_the_rigid_squeeze_law() -> None:
    """Constant 5 N, no rotation, eps 0.5 -> 0.89 in 0.4 s at 33 nodes, Dt = 0.01 s (model.md 10.5).

    Measured: e_y within 0.41 % and the film c - e_y within 1.6 % of squeeze_eccentricity_history
    (asserted 2 %, the issue's tolerance); max Dl/h_min 1.4e-3 (rigid limit).  Against the
    backward-Euler solution of the same ODE the film differs by 1.5 %: the 33-node force error
    (-2.6 % at eps 0.9, tests/verification/test_squeeze_film.py), not the time discretisation.
    """
    problem, ecc, ratios = _pure_squeeze(GRID, SQUEEZE_DT, SQUEEZE_STEPS)
    c, r, eta = problem.clearance, problem.radius, problem.viscosity
    t = np.arange(SQUEEZE_STEPS + 1) * SQUEEZE_DT
    exact = squeeze_eccentricity_history(t, SQUEEZE_EPS0, SQUEEZE_LOAD, r, c, eta)
    eps = ecc / c
    assert max(ratios) < 2e-3
    assert np.all(np.diff(eps) > 0), "the film thins monotonically"
    assert exact[-1] > 0.88
    assert np.abs(eps / exact - 1).max() <= 0.02
    assert np.abs((1 - eps) / (1 - exact) - 1).max() <= 0.02
    # backward Euler of d eps/dt = F / (c K(eps)) on the same steps
    implicit = [SQUEEZE_EPS0]
    for _ in range(SQUEEZE_STEPS):
        e0 = implicit[-1]

        def balance(e: float, e0: float = e0) -> float:
            return c * (e - e0) / SQUEEZE_DT * rigid_squeeze_force(r, c, eta, e, 1.0) - SQUEEZE_LOAD

        implicit.append(brentq(balance, e0, 1 - 1e-12, xtol=1e-15))
    assert np.abs((1 - eps) / (1 - np.array(implicit)) - 1).max() <= 0.02


def test_without_rotation_the_steady_start_is_the_floor() -> None:
    """omega = 0: no entrainment, so the only steady state is the boundary-film one, the contact
    carried by floor nodes at h_0 (measured: 97 % of 50 N on the floor, h_c = 20 nm at 17 nodes).
    A pure-squeeze march therefore starts from a prescribed state (prescribed_state)."""
    t = np.arange(10) / 10.0
    force = np.column_stack([0 * t, 0 * t + 50.0, 0 * t])
    profile = GaitProfile(t, force, np.zeros((10, 3)), name="squeeze")
    assert np.all(profile.angular_velocity(t) == 0.0)
    start = CycleSolver(_params(17), profile, 8).steady_start()
    assert start.floor_fraction > 0.9
    assert start.h_central_m == pytest.approx(20e-9, rel=1e-6)


def test_a_run_that_keeps_the_memory_keeps_the_reference_merits(
    cycle: tuple[CycleSolver, CycleResult], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The convergence scale of each step (NewtonSolver.reference_merit, a cold Hertzian start)
    is kept with the preconditioners by a keep_memory run (a preconditioner lineage's later wear
    updates) and computed afresh, once per step, by a run that clears the memory."""
    import hipwear.newton as newton

    built, result = cycle
    guesses = _nudged(result.steps)
    solver = CycleSolver(_params(), load_profile("prosim"), STEPS, kernel=built.problem.kernel)
    starts = [0]
    hertz = newton.hertz_start_deformed

    def counted(*args: object, **kwargs: object) -> object:
        starts[0] += 1
        return hertz(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(newton, "hertz_start_deformed", counted)
    solver.run(initial=guesses)
    assert starts[0] == STEPS, "one reference per step"
    kept = [solver.memory.reference(k) for k in range(STEPS)]
    assert all(r is not None and r > 0 for r in kept)
    solver.run(initial=guesses, keep_memory=True)
    assert starts[0] == STEPS, "nothing recomputed"
    assert [solver.memory.reference(k) for k in range(STEPS)] == kept
    solver.run(initial=guesses)
    assert starts[0] == 2 * STEPS, "recomputed after the memory was cleared"
