"""The split pass of the gait cycle (hipwear.cycle_split, hipwear.cycle_worker).

A 33-node, 10-step problem: its periodic cycle, re-run warm with the pass split in two, against
the same re-run in one march; the worker process against the in-process halves, bit for bit; the
worker's failure modes (killed, closed, a caller's script without a ``__main__`` guard).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from hipwear import get_preset
from hipwear.cycle_records import CycleResult, state_defect
from hipwear.cycle_split import SPLIT_FIT_FILMS, LocalHalves, split_film_weights, split_position
from hipwear.cycle_worker import ProcessHalves
from hipwear.errors import InvalidParameterError, SimulationError
from hipwear.gait import load_profile
from hipwear.simulation import Simulation
from hipwear.transient import CycleSolver
from hipwear.wear_params import RunSettings, WearLaw

GRID = 33
STEPS = 10


def _params():
    params = get_preset("head28")
    params.numerics.grid = GRID
    return params


@pytest.fixture(scope="module")
def periodic() -> tuple[CycleSolver, CycleResult]:
    """A cycle solver and its periodic cycle (cold start), unworn."""
    solver = CycleSolver(_params(), load_profile("prosim"), STEPS)
    return solver, solver.run()


def test_the_split_position_is_where_half_the_cycles_load_lies_behind() -> None:
    samples = load_profile("prosim").sample(100, "exact")
    load = np.linalg.norm(samples["F"], axis=1)
    # march from step 62 (the swing): the load summed from there reaches half at step 27
    assert split_position(load, 62) == 65
    order = (62 + np.arange(100)) % 100
    assert load[order[:65]].sum() < 0.5 * load.sum() <= load[order[:66]].sum()
    assert split_position(np.full(10, 300.0), 3) == 5  # constant load: the middle
    assert split_position(np.r_[1.0, np.zeros(9)], 0) == 1  # never the very first position ...
    assert split_position(np.r_[np.zeros(9), 1.0], 0) == 9  # ... nor past the last


def test_the_split_film_weights_fit_a_quadratic_in_the_cycles_worn_by_least_squares() -> None:
    np.testing.assert_allclose(split_film_weights([0, 1e5, 2e5, 3e5], 4e5), [0.75, -1.25, -0.75, 2.25])
    t = np.array([0.0, 1e5, 2e5, 2.5e5])  # uneven intervals (a shorter last update)
    quadratic = 3.0 - 2e-6 * t + 4e-12 * t**2
    w = split_film_weights(t, 3.1e5)
    assert w @ quadratic == pytest.approx(3.0 - 2e-6 * 3.1e5 + 4e-12 * 3.1e5**2, rel=1e-12)  # exact
    noisy = quadratic + np.array([1e-3, -1e-3, 1e-3, -1e-3])  # a least-squares fit, not interpolation
    assert w @ noisy != pytest.approx(w @ quadratic, rel=1e-6)
    for bad in ([0, 1e5, 2e5], [0, 2e5, 1e5, 3e5]):
        with pytest.raises(ValueError, match="increasing cycle counts"):
            split_film_weights(bad, 4e5)
    with pytest.raises(ValueError, match="below target"):
        split_film_weights([0, 1e5, 2e5, 3e5], 3e5)


def test_from_the_fifth_update_the_split_film_is_fitted_over_the_last_four_and_kept_in_the_file(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hipwear.results import load_simulation, write_results

    monkeypatch.setenv("HIPWEAR_PROCESSES", "1")
    sim = _simulation(6)
    k = sim.solver.split_step - 1
    films, solved_at = [], []
    for _ in range(4):
        solved_at.append(float(sim.cycles))
        sim.step()
        films.append(np.array(sim.restart.steps[k].film))  # type: ignore[union-attr]
    prior = sim.restart.prior  # type: ignore[union-attr]
    assert prior is not None and len(prior.earlier_split_films) == SPLIT_FIT_FILMS - 2
    for kept, film in zip((*prior.earlier_split_films, prior.split_film), films[:3], strict=True):
        np.testing.assert_array_equal(kept, film)
    fitted = sum(w * f for w, f in zip(split_film_weights(solved_at, float(sim.cycles)), films, strict=True))
    expected = np.clip(fitted, 0.5 * films[-1], 2.0 * films[-1])
    linear = sim._extrapolated_film(k, prior.split_film)
    np.testing.assert_array_equal(sim.split_film(), expected)
    assert linear is not None and not np.array_equal(linear, expected)
    sim.step()
    path = tmp_path / "r.nc"
    write_results(sim, path)
    loaded = load_simulation(path, cycles=700_000)
    start = sim.resume_state().restart.prior  # type: ignore[union-attr]
    assert start is not None and len(start.earlier_split_films) == SPLIT_FIT_FILMS - 2
    for a, b in zip(loaded.restart.prior.earlier_split_films, start.earlier_split_films, strict=True):  # type: ignore[union-attr]
        np.testing.assert_array_equal(a, b)


def test_the_writer_appends_while_the_earlier_split_films_grow(
    tmp_path, monkeypatch: pytest.MonkeyPatch, caplog
) -> None:
    """``restart_prior_earlier_split_films`` holds one film, then two: the write where it grows is
    a full one (no warning), the others append, and the last file equals a full write."""
    import logging

    from hipwear.results import open_results, write_results
    from hipwear.results_writer import ResultsWriter

    monkeypatch.setenv("HIPWEAR_PROCESSES", "1")
    sim = _simulation(6)
    out = tmp_path / "appended.nc"
    with caplog.at_level(logging.WARNING, logger="hipwear.results"):
        with ResultsWriter(out, background=False) as writer:
            for _ in range(6):
                sim.step()
                writer.submit(sim)
    assert not [r for r in caplog.records if "cannot append" in r.getMessage()]
    write_results(sim, tmp_path / "full.nc")
    x, y = open_results(tmp_path / "full.nc"), open_results(out)
    assert y.sizes["earlier_update"] == SPLIT_FIT_FILMS - 2
    for ds in (x, y):
        del ds.attrs["written"]
    assert y.identical(x)


def _rerun(solver: CycleSolver, base: CycleResult, halves, split_film=None) -> CycleResult:
    solver.halves = halves
    try:
        return solver.run(initial=base.steps, reference=base.last, split_film=split_film)
    finally:
        solver.halves = None


def test_a_confirmed_prediction_gives_the_one_march_cycle_within_the_tolerance(
    periodic: tuple[CycleSolver, CycleResult],
) -> None:
    """Re-run from its own periodic cycle, the pass's second half starts from that cycle's film
    (the prediction without a split film): the first half confirms it (measured: off by 0.18 %
    at step 3; 0.68 % at step 1, the split before session 39), and the two halves differ from
    the single march by no more than that seam, decaying along the march (0.13, 0.11, 0.10,
    0.06 %; 0 in the first half)."""
    solver, base = periodic
    serial = _rerun(solver, base, None)
    halves = LocalHalves(solver, 0.0)
    before = len(solver.split_outcomes)
    split = _rerun(solver, base, halves)
    (defect, accepted), *_ = solver.split_outcomes[before:]
    assert accepted and defect < solver.periodic_tolerance
    assert len(split.steps) == len(serial.steps) == STEPS
    gaps = [state_defect(a, b) for a, b in zip(serial.steps, split.steps, strict=True)]
    assert max(gaps) <= defect + 1e-4
    first = (solver.split_step - solver.warm_start_step) % STEPS  # the first half's steps
    second = [(solver.split_step + i) % STEPS for i in range(STEPS - first)]
    assert all(gaps[k] < 1e-12 for k in range(STEPS) if k not in second)  # the first half: one march


def test_a_wrong_prediction_is_solved_again_from_the_first_halfs_film(
    periodic: tuple[CycleSolver, CycleResult],
) -> None:
    """A predicted film 30 % too thick fails the check; the second half is solved again from the
    film the first half arrived at, and the pass is the single march's to the Newton tolerance
    (measured: within 3e-5; its warm starts are the first attempt's steps)."""
    solver, base = periodic
    serial = _rerun(solver, base, None)
    split_step = solver.split_step
    wrong = 1.3 * np.asarray(base.steps[split_step - 1].film)
    before = len(solver.split_outcomes)
    split = _rerun(solver, base, LocalHalves(solver, 0.0), split_film=wrong)
    (defect, accepted), *_ = solver.split_outcomes[before:]
    assert not accepted and defect > 0.2
    worst = max(state_defect(a, b) for a, b in zip(serial.steps, split.steps, strict=True))
    assert worst < 1e-3
    with pytest.raises(InvalidParameterError, match="split_film"):
        solver.run(initial=base.steps, split_film=-wrong)


class _RecordingHalves(LocalHalves):
    """In-process halves that keep each job and its results."""

    def __init__(self, solver: CycleSolver) -> None:
        super().__init__(solver, 0.0)
        self.done: list[tuple] = []

    def finish(self):
        job = self._job
        results = super().finish()
        self.done.append((job, results))
        return results


def test_a_half_solved_again_rejoins_the_first_attempt_once_within_the_tolerance(
    periodic: tuple[CycleSolver, CycleResult], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A prediction 2 % off fails the check; the second half solved again from the first half's
    film stops at the first step within the periodicity tolerance of the first attempt's and keeps
    the attempt's later steps (split at step 1, a second half of 6 steps; measured: 4 of them
    solved again, the two kept steps 0.79 and 0.48 % from the single march, the solved ones
    within 3e-5 of it)."""
    solver, base = periodic
    monkeypatch.setattr(CycleSolver, "split_step", property(lambda self: 1))
    serial = _rerun(solver, base, None)
    wrong = 1.02 * np.asarray(base.steps[solver.split_step - 1].film)
    halves = _RecordingHalves(solver)
    split = _rerun(solver, base, halves, split_film=wrong)
    (first_job, attempt), (redo_job, again) = halves.done
    assert redo_job.rejoin == solver.periodic_tolerance and first_job.rejoin is None
    solved = [not np.array_equal(a.film, b.film) for a, b in zip(attempt, again, strict=True)]
    kept = solved.index(False)
    assert 0 < kept < len(again) and not any(solved[kept:])  # solved up to the rejoin, then the attempt's
    assert all(again[i] is attempt[i] for i in range(kept, len(again)))
    assert state_defect(attempt[kept - 1], again[kept - 1]) < solver.periodic_tolerance
    assert all(state_defect(attempt[i], again[i]) >= solver.periodic_tolerance for i in range(kept - 1))
    gaps = [state_defect(a, b) for a, b in zip(serial.steps, split.steps, strict=True)]
    assert max(gaps) < solver.periodic_tolerance
    redone = [redo_job.steps[i] for i in range(kept)]
    assert max(gaps[k] for k in redone) < 1e-4  # the solved steps: the single march's


def _simulation(updates: int, **settings) -> Simulation:
    return Simulation(
        _params(),
        WearLaw(update_interval=100_000),
        RunSettings(cycles=updates * 100_000, steps=STEPS, **settings),
    )


def _run(updates: int, processes: str, monkeypatch: pytest.MonkeyPatch) -> Simulation:
    monkeypatch.setenv("HIPWEAR_PROCESSES", processes)
    sim = _simulation(updates)
    try:
        sim.run()
    finally:
        sim.close()
    return sim


def test_the_worker_process_gives_the_in_process_results_bit_for_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    local = _run(4, "1", monkeypatch)
    worker = _run(4, "2", monkeypatch)
    assert isinstance(local.solver.halves, LocalHalves) and isinstance(worker.solver.halves, ProcessHalves)
    assert len(local.solver.split_outcomes) == 3  # every update after the first
    assert local.solver.split_outcomes == worker.solver.split_outcomes
    np.testing.assert_array_equal(worker.state.cup_depth, local.state.cup_depth)
    np.testing.assert_array_equal(worker.state.head_depth, local.state.head_depth)
    assert local.restart is not None and worker.restart is not None
    for a, b in zip(local.restart.steps, worker.restart.steps, strict=True):
        np.testing.assert_array_equal(b.pressure, a.pressure)
        np.testing.assert_array_equal(b.film, a.film)
        assert b.grid is worker.grid and not b.film.flags.writeable


def test_the_split_changes_the_wear_only_within_the_tolerance(monkeypatch: pytest.MonkeyPatch) -> None:
    split = _run(4, "1", monkeypatch)
    monkeypatch.setenv("HIPWEAR_PROCESSES", "1")
    serial = _simulation(4, split_cycle="off")
    assert serial.solver.halves is None
    serial.run()
    v_split, v_serial = split.state.volumes()[0], serial.state.volumes()[0]
    assert v_split == pytest.approx(v_serial, rel=2e-3)


def _worker_pid(sim: Simulation) -> int:
    halves = sim.solver.halves
    assert isinstance(halves, ProcessHalves) and halves._process is not None
    return halves._process.pid


def test_a_killed_worker_is_a_named_error_and_the_updates_so_far_are_kept(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("HIPWEAR_PROCESSES", "2")
    sim = _simulation(4)
    gen = sim.snapshots()
    next(gen), next(gen)  # the second update started the worker
    os.kill(_worker_pid(sim), signal.SIGKILL)
    with pytest.raises(SimulationError, match="worker process ended unexpectedly") as err:
        next(gen)
    assert len(sim.history) == 2 and err.value.result == sim.history
    snap = sim.step()  # a new worker takes over
    assert snap.index == 3
    sim.close()


def test_close_ends_the_worker_and_a_bad_process_count_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HIPWEAR_PROCESSES", "2")
    sim = _simulation(2)
    sim.run()
    halves = sim.solver.halves
    assert isinstance(halves, ProcessHalves)
    process = halves._process
    assert process is not None and process.poll() is None
    sim.close()
    assert process.poll() is not None
    monkeypatch.setenv("HIPWEAR_PROCESSES", "3")
    with pytest.raises(InvalidParameterError, match="HIPWEAR_PROCESSES must be 1 or 2"):
        _simulation(2)
    monkeypatch.setenv("HIPWEAR_PROCESSES", "2")
    assert _simulation(2, split_cycle="off").solver.halves is None


def test_a_script_without_a_main_guard_runs_the_worker_once() -> None:
    """The worker is a fresh interpreter, not multiprocessing's spawn (which would import the
    caller's script again): a plain script works, and its worker ends with it."""
    script = (
        "from hipwear import Simulation, get_preset\n"
        "from hipwear.wear_params import RunSettings, WearLaw\n"
        "p = get_preset('head28'); p.numerics.grid = 33\n"
        "sim = Simulation(p, WearLaw(update_interval=100_000), RunSettings(cycles=300_000, steps=10))\n"
        "sim.run()\n"
        "print('done', len(sim.history), sim.solver.halves._process.pid)\n"
    )
    env = os.environ | {"HIPWEAR_PROCESSES": "2"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split()
    assert lines[:2] == ["done", "3"] and out.stdout.count("done") == 1
    pid = int(lines[2])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and os.path.exists(f"/proc/{pid}") and _state(pid) != "Z":
        time.sleep(0.1)
    assert not os.path.exists(f"/proc/{pid}") or _state(pid) == "Z"


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return "gone"


def test_a_prediction_is_kept_in_the_results_file(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    from hipwear.results import load_simulation, write_results

    monkeypatch.setenv("HIPWEAR_PROCESSES", "1")
    sim = _simulation(3)
    sim.run()
    path = tmp_path / "r.nc"
    write_results(sim, path)
    loaded = load_simulation(path, cycles=400_000)
    assert sim.restart is not None and sim.restart.prior is not None
    prior = loaded.restart.prior  # type: ignore[union-attr]
    assert prior is not None and prior.split_film is not None
    np.testing.assert_array_equal(prior.split_film, sim.restart.prior.split_film)
    film = sim.split_film()
    assert film is not None
    np.testing.assert_array_equal(loaded.split_film(), film)
    assert replace(sim.restart.prior, split_film=None).split_film is None


def test_split_films_of_another_step_are_not_used_after_a_resume(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file keeps the step its split films are of; a file of another split resumes without them
    (the second half then starts from the restart cycle's own film: ``split_film()`` None for one
    update); one that does not say (written before session 36) is taken as of the split's step."""
    import xarray as xr

    from hipwear.results import load_simulation, write_results

    monkeypatch.setenv("HIPWEAR_PROCESSES", "1")
    sim = _simulation(3)
    sim.run()
    path = tmp_path / "r.nc"
    write_results(sim, path)
    k = sim.solver.split_step - 1
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert int(ds["restart_prior_split_film"].attrs["step"]) == k
        moved = ds.load()
    for attrs, kept in (({"step": k - 3}, False), ({}, True)):  # another step; no step (older file)
        moved["restart_prior_split_film"].attrs = attrs
        other = tmp_path / "other.nc"
        moved.to_netcdf(other, engine="h5netcdf")
        loaded = load_simulation(other, cycles=400_000)
        prior = loaded.restart.prior  # type: ignore[union-attr]
        assert prior is not None
        np.testing.assert_array_equal(prior.start_film, sim.restart.prior.start_film)  # type: ignore[union-attr]
        if kept:
            assert prior.split_step == k
            np.testing.assert_array_equal(loaded.split_film(), sim.split_film())  # type: ignore[arg-type]
        else:
            assert prior.split_film is None and prior.split_step is None
            assert loaded.split_film() is None


def test_a_worker_that_cannot_start_is_a_named_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HIPWEAR_PROCESSES", "2")
    sim = _simulation(3)
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    sim.step()  # the first update has no split pass: the worker started ahead of it is not needed yet
    with pytest.raises(SimulationError, match="could not start the half-cycle worker process"):
        sim.step()
    assert len(sim.history) == 1


def test_the_worker_starts_during_the_first_update_when_more_follow(monkeypatch: pytest.MonkeyPatch) -> None:
    """ProcessHalves.prepare: the worker's interpreter starts beside the first update (one march),
    not at the second update's split pass; a one-update run starts none."""
    monkeypatch.setenv("HIPWEAR_PROCESSES", "2")
    one = _simulation(1)
    one.run()
    halves = one.solver.halves
    assert isinstance(halves, ProcessHalves) and halves._process is None and halves._sending is None
    sim = _simulation(2)
    sim.step()
    halves = sim.solver.halves
    assert isinstance(halves, ProcessHalves) and halves._process is not None
    process = halves._process
    assert process.poll() is None and halves._seq == 0  # started, no job sent yet
    sim.step()
    assert halves._process is process and halves._seq >= 1  # the same worker took the split pass
    sim.close()
    assert process.poll() is not None and halves._sending is None
