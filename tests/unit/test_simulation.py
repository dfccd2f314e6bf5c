"""Wear driver, results files and report (issue 4; model.md 7.2, 10.2).

One short real simulation (33 nodes, 10 steps per cycle, 3 updates of 1e5 cycles) is shared by
most tests: the physics of the wear law and the maps is tested in test_wear.py, the transient
solver in test_transient.py; here the driver, its bookkeeping, the file and the resume.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from hipwear import get_preset
from hipwear.cycle_records import CycleResult
from hipwear.errors import ConvergenceError, InvalidParameterError, ResultsFileError, SimulationError
from hipwear.report import report_data, wear_rates_per_mc
from hipwear.results import (
    SCHEMA_VERSION,
    check_writable,
    load_simulation,
    open_results,
    to_dataset,
    write_results,
)
from hipwear.results_writer import ResultsWriter
from hipwear.simulation import PriorCycle, Simulation, Snapshot
from hipwear.wear import CycleWearAccumulator, sliding_speed, wear_rate
from hipwear.wear_params import RunSettings, WearLaw
from tests.results_compare import assert_same_results

GRID = 33
STEPS = 10
INTERVAL = 100_000
UPDATES = 3


def _params():
    params = get_preset("head28")
    params.numerics.grid = GRID
    return params


def _simulation(updates: int = UPDATES, **settings: object) -> Simulation:
    return Simulation(
        _params(),
        WearLaw(update_interval=INTERVAL),
        RunSettings(cycles=updates * INTERVAL, steps=STEPS, **settings),
    )


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> tuple[Simulation, Path]:
    """The shared simulation, run to the end with the results file written after every update.

    A copy of the file after the second update is kept as ``part.nc`` beside it.
    """
    sim = _simulation()
    path = tmp_path_factory.mktemp("run") / "h28.nc"
    for snap in sim.snapshots():
        write_results(sim, path)
        if snap.index == 2:
            shutil.copyfile(path, path.with_name("part.nc"))
    return sim, path


def test_bad_settings_are_refused_before_any_work() -> None:
    with pytest.raises(InvalidParameterError, match="smaller than the update interval"):
        Simulation(_params(), WearLaw(update_interval=INTERVAL), RunSettings(cycles=INTERVAL // 2))
    with pytest.raises(InvalidParameterError, match="coefficient"):
        WearLaw(coefficient=0.0)
    with pytest.raises(InvalidParameterError, match="gait profile 'walking'"):
        Simulation(_params(), settings=RunSettings(gait="walking", cycles=INTERVAL))


def test_snapshots_count_cycles_and_are_immutable(finished: tuple[Simulation, Path]) -> None:
    sim, _ = finished
    assert sim.finished and sim.cycles == UPDATES * INTERVAL
    assert [s.cycles for s in sim.history] == [INTERVAL * (k + 1) for k in range(UPDATES)]
    snap = sim.history[-1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        snap.cycles = 0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        snap.wear_depth_cup[0, 0] = 1.0
    with pytest.raises(InvalidParameterError, match="finished"):
        sim.step()


def test_cup_and_head_volumes_agree_at_every_update(finished: tuple[Simulation, Path]) -> None:
    """Acceptance 1: |V_cup - V_head| / V_cup < 1 % at every update (model.md 7.2)."""
    sim, _ = finished
    volumes = np.array([[s.volume_cup_m3, s.volume_head_m3] for s in sim.history])
    assert np.all(volumes > 0)
    assert np.all(np.diff(volumes[:, 0]) > 0)
    np.testing.assert_array_less(np.abs(volumes[:, 0] - volumes[:, 1]) / volumes[:, 0], 0.01)


def test_explicit_update_adds_interval_times_the_cycle_wear() -> None:
    """W4 (``update_scheme="explicit"``): d(N + DN) = d(N) + DN d^cycle on both grids."""
    law = WearLaw(update_interval=INTERVAL, update_scheme="explicit")
    sim = Simulation(_params(), law, RunSettings(cycles=2 * INTERVAL, steps=STEPS))
    sim.run()
    before, after = sim.history[0], sim.history[1]
    np.testing.assert_allclose(
        after.wear_depth_cup, before.wear_depth_cup + INTERVAL * after.cycle_wear.cup, rtol=1e-12, atol=1e-22
    )
    np.testing.assert_allclose(
        after.wear_depth_head,
        before.wear_depth_head + INTERVAL * after.cycle_wear.head,
        rtol=1e-12,
        atol=1e-22,
    )
    assert after.volume_cup_m3 == pytest.approx(
        before.volume_cup_m3 + INTERVAL * after.cycle_wear.volume_cup_m3, rel=1e-12
    )


def test_max_deposit_shortens_the_updates_that_would_deposit_more(
    finished: tuple[Simulation, Path], tmp_path: Path
) -> None:
    """With ``max_deposit`` no update adds more depth than that on either surface: the first
    update covers only the cycles that deposit it, and the run still ends at the requested cycles.
    The limit and the variable intervals survive the results file and a resume."""
    first = finished[0].history[0]
    limit_nm = 0.4 * max(first.max_depth_cup_m, first.max_depth_head_m) * 1e9
    law = WearLaw(update_interval=INTERVAL, max_deposit=limit_nm)
    sim = Simulation(_params(), law, RunSettings(cycles=INTERVAL, steps=STEPS))
    path = tmp_path / "limited.nc"
    snap = sim.step()
    write_results(sim, path)
    assert snap.interval == int(
        limit_nm * 1e-9 / max(first.cycle_wear.cup.max(), first.cycle_wear.head.max())
    )
    assert 0 < snap.interval < INTERVAL
    resumed = load_simulation(path)
    assert resumed.wear.max_deposit == pytest.approx(limit_nm)
    previous = (snap.max_depth_cup_m, snap.max_depth_head_m, snap.wear_depth_cup, snap.wear_depth_head)
    for snap in resumed.snapshots():
        assert snap.max_depth_cup_m - previous[0] <= limit_nm * 1e-9 * (1 + 1e-12)
        assert snap.max_depth_head_m - previous[1] <= limit_nm * 1e-9 * (1 + 1e-12)
        assert np.max(snap.wear_depth_cup - previous[2]) <= limit_nm * 1e-9 * (1 + 1e-12)
        assert np.max(snap.wear_depth_head - previous[3]) <= limit_nm * 1e-9 * (1 + 1e-12)
        previous = (snap.max_depth_cup_m, snap.max_depth_head_m, snap.wear_depth_cup, snap.wear_depth_head)
    assert resumed.cycles == INTERVAL and len(resumed.history) >= 3
    assert sum(s.interval for s in resumed.history) == INTERVAL


def test_every_update_wears_with_a_periodic_cycle(finished: tuple[Simulation, Path]) -> None:
    sim, _ = finished
    assert sim.history[0].cycles_solved >= 2  # cold start: periodicity needs two cycles
    for snap in sim.history:
        # periodic by the step-wise rule or by reproducing its start state (hipwear.transient)
        assert min(snap.cycle.change, snap.cycle.state_defect) < RunSettings().periodic_tolerance
        assert snap.cycle.load_error.max() < 1e-3


def test_the_cycle_wear_is_the_wear_of_the_accepted_cycle(finished: tuple[Simulation, Path]) -> None:
    """The wear of an update is that of the cycle the solver accepted, step by step, also where
    it is a window of two passes (the cycle solver's rolling window; in this run updates 2 and 3
    are, their second pass ending after 5 of the 10 steps, seen in the solver's log in session
    23): recomputed from the restart cycle's steps, the last update's cycle wear comes out the same."""
    sim, _ = finished
    assert sim.restart is not None
    samples = sim.profile.sample(STEPS, sim.settings.kinematics)
    acc = CycleWearAccumulator(sim.grid, sim.head_grid)
    for k, step in enumerate(sim.restart.steps):
        rate = wear_rate(step.pressure, step.film, sliding_speed(sim.grid, samples["omega"][k]), sim.wear)
        acc.add_step(rate, samples["Q"][k], sim.time_step)
    volume_cup, volume_head = acc.volumes()
    wear = sim.history[-1].cycle_wear
    assert wear.volume_cup_m3 == pytest.approx(volume_cup, rel=1e-12)
    assert wear.volume_head_m3 == pytest.approx(volume_head, rel=1e-12)
    cup, _ = acc.maps()
    np.testing.assert_allclose(wear.cup, cup, rtol=1e-12, atol=1e-30)


def test_the_warm_start_extrapolates_the_last_two_periodic_cycles(finished: tuple[Simulation, Path]) -> None:
    """:meth:`Simulation.warm_start`: exact for solutions linear in the cycles worn, with the
    ratio of the last two update intervals; p >= 0 and 0 where the latest cycle is cavitated;
    the start film clipped to [F_u / 2, 2 F_u]."""
    full, _ = finished
    begin = full.solver.warm_start_step
    steps = full.restart.steps  # type: ignore[union-attr]
    p0 = np.stack([s.pressure for s in steps])
    e0 = np.stack([s.eccentricity_m for s in steps])
    f0 = np.asarray(steps[begin - 1].film)
    slope_p, slope_e = 0.1 * p0, np.array([1e-9, -2e-9, 3e-9])
    now = tuple(
        dataclasses.replace(s, pressure=p0[k] + slope_p[k], eccentricity_m=e0[k] + slope_e)
        for k, s in enumerate(steps)
    )
    thinner = np.where(np.arange(f0.size).reshape(f0.shape) % 2 == 0, 1.2, 0.4) * f0
    now = (*now[: begin - 1], dataclasses.replace(now[begin - 1], film=thinner), *now[begin:])
    sim = copy.copy(full)
    sim.restart = dataclasses.replace(full.restart, steps=now, prior=PriorCycle(p0, e0, f0))  # type: ignore[arg-type]
    # the interval that made X_u from X_(u-1) was twice the one that will follow: r = 1/2
    sim.history = [dataclasses.replace(full.history[0], interval=2 * INTERVAL), full.history[1]]
    initial, film = sim.warm_start()
    assert initial is not None and film is not None
    for k, step in enumerate(initial):
        np.testing.assert_allclose(step.pressure, p0[k] + 1.5 * slope_p[k], rtol=1e-12)
        assert np.all(step.pressure[p0[k] == 0.0] == 0.0)
        np.testing.assert_allclose(step.eccentricity_m, e0[k] + 1.5 * slope_e, rtol=1e-12, atol=1e-21)
    # 1.2 F -> 1.3 F; 0.4 F -> 0.1 F, clipped to 0.2 F
    expected = np.where(thinner > f0, 1.3 * f0, 0.2 * f0)
    np.testing.assert_allclose(film, expected, rtol=1e-12)
    # before the third update there is nothing to extrapolate from
    sim.history = full.history[:1]
    assert sim.warm_start() == (now, None)


def test_the_file_keeps_the_cycle_of_the_update_before(finished: tuple[Simulation, Path]) -> None:
    """The restart's earlier cycle (``restart_prior_*``) is the restart cycle of the file written
    one update before, so a resumed run extrapolates from the same two cycles."""
    _, path = finished
    final, part = open_results(path), open_results(path.with_name("part.nc"))
    np.testing.assert_array_equal(final["restart_prior_pressure"].values, part["restart_pressure"].values)
    np.testing.assert_array_equal(
        final["restart_prior_eccentricity"].values, part["restart_eccentricity"].values
    )
    begin = load_simulation(path).solver.warm_start_step
    np.testing.assert_array_equal(
        final["restart_prior_start_film"].values, part["restart_film"].values[begin - 1]
    )


def test_results_file_layout(finished: tuple[Simulation, Path]) -> None:
    sim, path = finished
    ds = open_results(path)
    assert ds.attrs["schema_version"] == SCHEMA_VERSION
    assert ds.sizes["cycle"] == UPDATES and ds.sizes["step"] == STEPS
    assert ds.sizes["theta"] == ds.sizes["phi"] == GRID
    assert ds.sizes["phi_head"] == 2 * (GRID - 1)
    assert list(ds["cycles"].values) == [s.cycles for s in sim.history]
    units = {
        "volume_cup": "mm^3",
        "volume_head": "mm^3",
        "max_depth_cup": "um",
        "max_depth_head": "um",
        "wear_depth_cup": "um",
        "wear_depth_head": "um",
        "h_min": "nm",
        "h_central": "nm",
        "p_max": "MPa",
        "mean_pressure": "MPa",
        "mean_film": "nm",
    }
    for name, unit in units.items():
        assert ds[name].attrs["units"] == unit, name
    assert ds["wear_depth_cup"].dims == ("cycle", "theta", "phi")
    assert ds["wear_depth_head"].dims == ("cycle", "theta_head", "phi_head")
    assert ds["h_min"].dims == ("cycle", "step")
    last = sim.history[-1]
    assert float(ds["volume_cup"][-1]) == pytest.approx(last.volume_cup_m3 * 1e9, rel=1e-12)
    assert float(ds["max_depth_head"][-1]) == pytest.approx(last.max_depth_head_m * 1e6, rel=1e-12)
    assert ds.attrs["complete"] == 1
    assert '"update_interval": 100000' in ds.attrs["wear_law"]
    assert not list(path.parent.glob(".*.tmp")), "temporary file left behind"


def test_resume_repeats_the_uninterrupted_run(finished: tuple[Simulation, Path]) -> None:
    """Acceptance 5 (in one process): the file after 2 updates, reloaded and finished: same results."""
    full, path = finished
    resumed = load_simulation(path.with_name("part.nc"))
    assert resumed.cycles == 2 * INTERVAL and not resumed.finished
    resumed.run()
    assert_same_results(to_dataset(full), to_dataset(resumed))


SHORT = 10_000  # an update interval after which 33-node updates take mostly one cycle from the third on


def _lineage_run(lineage: int, updates: int = 7) -> Simulation:
    return Simulation(
        _params(),
        WearLaw(update_interval=SHORT),
        RunSettings(cycles=updates * SHORT, steps=STEPS, preconditioner_lineage=lineage),
    )


def test_a_resumed_run_repeats_the_preconditioner_lineage_it_stopped_in(tmp_path: Path) -> None:
    """Acceptance 5 with preconditioners kept across updates (the lineage, hipwear.simulation):
    the file stores the state the lineage started from (``restart_update``), and a run resumed
    from the file of any update repeats the updates since and ends equal to the uninterrupted
    run (1e-9), its repeated updates equal to the file's.  Kept preconditioners change the
    results at the Newton tolerance (a run without them differs, by less than 1e-5), which is
    why the lineage is repeated rather than resumed with nothing stored."""
    full = _lineage_run(3)
    restart_updates = []
    for snap in full.snapshots():
        write_results(full, tmp_path / f"u{snap.index}.nc")
        restart_updates.append(int(open_results(tmp_path / f"u{snap.index}.nc")["restart_update"]))
    # most updates from the third take one cycle, so lineages form (a failed split's rejoined steps
    # can cost one of them a second cycle: since session 39 update 5 takes two)
    assert sum(s.cycles_solved == 1 for s in full.history[2:]) >= 4, "one cycle from the third, but one"
    assert all(1 <= r <= k for k, r in enumerate(restart_updates, start=1))
    assert any(r < k for k, r in enumerate(restart_updates, start=1)), "a lineage was stored"
    expected = to_dataset(full)
    for k in range(1, len(restart_updates) + 1):
        resumed = load_simulation(tmp_path / f"u{k}.nc", cycles=full.settings.cycles)
        assert len(resumed.history) == restart_updates[k - 1] and len(resumed.file_history) == k
        for snap in resumed.snapshots():
            if snap.index <= k:  # a repeated update: as the file has it (units converted there)
                kept = resumed.file_history[snap.index - 1]
                assert snap.volume_cup_m3 == pytest.approx(kept.volume_cup_m3, rel=1e-12)
                assert snap.max_depth_head_m == pytest.approx(kept.max_depth_head_m, rel=1e-12)
        assert_same_results(expected, to_dataset(resumed))
    plain = _lineage_run(1)
    plain.run()
    change = abs(plain.history[-1].volume_cup_m3 / full.history[-1].volume_cup_m3 - 1.0)
    assert 1e-13 < change < 1e-5


def test_failure_keeps_what_was_computed(
    finished: tuple[Simulation, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    sim = load_simulation(finished[1].with_name("part.nc"))
    state = sim.state.cup_depth.copy()

    def fail(*args: object, **kwargs: object) -> None:
        raise ConvergenceError("step 3 did not converge")

    monkeypatch.setattr(sim.solver, "run", fail)
    with pytest.raises(SimulationError, match=r"update 3 .*step 3 did not converge") as info:
        sim.step()
    assert isinstance(info.value.result, list) and len(info.value.result) == 2
    assert isinstance(info.value.result[0], Snapshot)
    assert len(sim.history) == 2 and sim.cycles == 2 * INTERVAL
    np.testing.assert_array_equal(sim.state.cup_depth, state)


def test_non_finite_wear_stops_without_updating(
    finished: tuple[Simulation, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    full, path = finished
    sim = load_simulation(path.with_name("part.nc"))
    state = sim.state.cup_depth.copy()
    last = full.history[-1]
    cup = np.array(last.cycle_wear.cup)
    cup[GRID // 2, GRID // 2] = np.nan
    poisoned = dataclasses.replace(last.cycle_wear, cup=cup)
    periodic = CycleResult(
        cycles=(last.cycle,), steps=full.restart.steps, grid=sim.grid, periodic=True, seconds=0.0
    )
    monkeypatch.setattr(sim, "run_cycle", lambda keep_preconditioners=False: (periodic, poisoned, 1))
    with pytest.raises(SimulationError, match="non-finite") as info:
        sim.step()
    assert len(info.value.result) == 2 and sim.cycles == 2 * INTERVAL
    np.testing.assert_array_equal(sim.state.cup_depth, state)


def test_results_file_errors(tmp_path: Path, finished: tuple[Simulation, Path]) -> None:
    existing = tmp_path / "x.nc"
    existing.write_bytes(b"")
    with pytest.raises(ResultsFileError, match="exists; use --force"):
        check_writable(existing)
    assert check_writable(existing, force=True) == existing
    with pytest.raises(ResultsFileError, match="does not exist"):
        check_writable(tmp_path / "missing" / "x.nc")
    with pytest.raises(ResultsFileError, match="folder"):
        check_writable(tmp_path)
    with pytest.raises(ResultsFileError, match="cannot read"):
        open_results(existing)
    with pytest.raises(ResultsFileError, match="nothing to save"):
        to_dataset(_simulation(updates=1))
    _, path = finished
    with pytest.raises(InvalidParameterError, match="below the 300000 cycles"):
        load_simulation(path, cycles=INTERVAL)


def _same_file(expected: Path, actual: Path) -> None:
    """Assert two results files hold the same dataset: values, dims, coordinates, attributes
    (but the time of writing)."""
    x, y = open_results(expected), open_results(actual)
    for ds in (x, y):
        del ds.attrs["written"]
    assert y.identical(x)


def _spy_appends(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Record the outcome of every append the results writer tries (hipwear.results._append)."""
    import hipwear.results as results

    appended: list[bool] = []
    results_append = results._append

    def spy(*args: object) -> bool:
        appended.append(results_append(*args))  # type: ignore[arg-type]
        return appended[-1]

    monkeypatch.setattr(results, "_append", spy)
    return appended


def _spy_copies(monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    """Record the source of every whole-file copy a results write makes (hipwear.results)."""
    import hipwear.results as results

    copies: list[Path] = []
    copyfile = results.shutil.copyfile

    def spy(src: Path, dst: Path) -> Path:
        copies.append(Path(src))
        return Path(copyfile(src, dst))

    monkeypatch.setattr(results.shutil, "copyfile", spy)
    return copies


def test_appended_results_equal_a_full_write_at_every_update(
    tmp_path: Path, finished: tuple[Simulation, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The writer's later writes append the new update to a copy of its last file
    (hipwear.results.commit_results); each file equals a full write of the same history."""
    appended = _spy_appends(monkeypatch)
    sim, _ = finished
    history = sim.history
    out = tmp_path / "appended.nc"
    try:
        for background in (True, False):
            writer = ResultsWriter(out, background=background)
            for k in range(1, UPDATES + 1):
                sim.history = history[:k]
                writer.submit(sim)
                writer.wait()
                write_results(sim, tmp_path / "full.nc")
                _same_file(tmp_path / "full.nc", out)
            writer.close()
    finally:
        sim.history = history
    # the first write of each writer is a full one; the later ones append (4 calls, all succeed)
    assert appended == [True] * 2 * (UPDATES - 1)


def test_the_writer_appends_to_its_kept_previous_version_in_place(
    tmp_path: Path, finished: tuple[Simulation, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """From its third write on the writer copies nothing: it appends to the file's previous version,
    kept beside it, and renames that over the file (hipwear.results_writer); the restart variables
    are not written again where the state they come from is the same; close() removes the kept
    file.  Each file equals a full write; a kept file that went missing makes the write copy."""
    import hipwear.results as results
    import hipwear.results_writer as results_writer

    copies = _spy_copies(monkeypatch)
    unchanged: list[frozenset[str]] = []
    write_into = results_writer.write_into

    def spy_write(*args: object) -> bool:
        unchanged.append(args[3])  # type: ignore[arg-type]
        return write_into(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(results_writer, "write_into", spy_write)
    sim, _ = finished
    state = sim.resume_state()
    monkeypatch.setattr(sim, "resume_state", lambda: state)  # one lineage: the same restart state
    history = sim.history
    out = tmp_path / "kept.nc"
    kept = tmp_path / f".kept.nc.{os.getpid()}.kept.tmp"
    writer = ResultsWriter(out, background=False)
    try:
        for k in (1, 2, 3):
            sim.history = history[:k]
            writer.submit(sim)
            write_results(sim, tmp_path / "full.nc")
            _same_file(tmp_path / "full.nc", out)
            assert kept.is_file() == (k >= 2)  # the version before the last one
        # write 1 is a full one, write 2 copies the file, write 3 copies nothing
        assert copies == [out]
        assert unchanged[:2] == [frozenset(), frozenset()]
        restart = {name for name in results.ResultsUpdate.of(sim).fixed if name.startswith("restart_")}
        assert restart and unchanged[2] == restart
        writer.close()
        assert not kept.exists() and not list(tmp_path.glob(".*.tmp"))
        # a writer whose kept version went missing copies again (and the file is still right)
        copies.clear()
        writer = ResultsWriter(out, background=False)
        for k in (1, 2):
            sim.history = history[:k]
            writer.submit(sim)
        kept.unlink()
        sim.history = history
        writer.submit(sim)
        _same_file(tmp_path / "full.nc", out)
        assert copies == [out, out]
        writer.close()
    finally:
        sim.history = history
    assert not list(tmp_path.glob(".*.tmp"))


def test_the_writer_does_not_change_a_version_that_a_reader_holds_open(
    tmp_path: Path, finished: tuple[Simulation, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A reader that opened the file before the write that replaced it still holds that version
    (kept beside the file); the next write must not append to it in place but copy (the reader
    reads what it opened)."""
    import h5py

    copies = _spy_copies(monkeypatch)
    sim, _ = finished
    history = sim.history
    out = tmp_path / "read.nc"
    writer = ResultsWriter(out, background=False)
    try:
        sim.history = history[:1]
        writer.submit(sim)
        with h5py.File(out, "r") as reader:  # version 1, kept from write 2 on
            for k in (2, 3):
                sim.history = history[:k]
                writer.submit(sim)
            assert reader["cycles"].shape == (1,)
            assert int(reader["cycles"][0]) == history[0].cycles
        assert copies == [out, out]  # write 3 copied: version 1 was open
        write_results(sim, tmp_path / "full.nc")
        _same_file(tmp_path / "full.nc", out)
        writer.close()
    finally:
        sim.history = history
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_resumed_writer_appends_after_the_updates_its_file_holds(
    tmp_path: Path, finished: tuple[Simulation, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """ResultsWriter(written=k) (hipwear run --resume): no write until the simulation has more than
    the k updates the file holds, then an append after them (no full rewrite of the history)."""
    appended = _spy_appends(monkeypatch)
    sim, path = finished
    history = sim.history
    out = tmp_path / "resumed.nc"
    try:
        sim.history = history[:2]
        write_results(sim, out)
        before = out.read_bytes()
        writer = ResultsWriter(out, background=False, written=2)
        sim.history = history[:1]  # the repeated updates of a resume: the file holds them
        writer.submit(sim)
        sim.history = history[:2]
        writer.submit(sim)
        assert out.read_bytes() == before and appended == []
        sim.history = history
        writer.submit(sim)
        writer.close()
    finally:
        sim.history = history
    assert appended == [True]
    _same_file(path, out)
    with pytest.raises(ValueError, match="written must be a whole number"):
        ResultsWriter(out, written=-1)


def test_a_file_changed_behind_the_writer_is_rewritten_in_full(
    tmp_path: Path, finished: tuple[Simulation, Path]
) -> None:
    sim, path = finished
    history = sim.history
    out = tmp_path / "x.nc"
    writer = ResultsWriter(out, background=False)
    try:
        sim.history = history[:2]
        writer.submit(sim)
        sim.history = history[:1]
        write_results(sim, out)  # another program put a shorter file there
        sim.history = history
        writer.submit(sim)
    finally:
        sim.history = history
    _same_file(path, out)
    to_dataset(sim).to_netcdf(out, engine="netcdf4")  # the same updates, but no unlimited dimension
    assert write_results(sim, out, written=UPDATES - 1) == out
    _same_file(path, out)


def test_the_background_writer_writes_the_results_as_they_were_at_submit(
    tmp_path: Path, finished: tuple[Simulation, Path]
) -> None:
    """What the run changes after submit() returns (history, wear depths in place) is not written."""
    sim, path = finished
    out = tmp_path / "bg.nc"
    writer = ResultsWriter(out)
    assert writer.background
    history, cup, head = sim.history, sim.state.cup_depth.copy(), sim.state.head_depth.copy()
    writer.submit(sim)
    sim.history = history[:1]
    sim.state.cup_depth[...] = -1.0
    sim.state.head_depth[...] = -1.0
    try:
        writer.close()
    finally:
        sim.history = history
        np.copyto(sim.state.cup_depth, cup)
        np.copyto(sim.state.head_depth, head)
    _same_file(path, out)
    assert not list(tmp_path.glob(".*.tmp"))
    assert writer._thread is None
    writer.close()  # nothing in flight: nothing to wait for


def test_a_failed_background_write_is_raised_by_the_next_call(
    tmp_path: Path, finished: tuple[Simulation, Path]
) -> None:
    sim, _ = finished
    writer = ResultsWriter(tmp_path / "gone" / "x.nc", background=True)
    writer.submit(sim)  # the folder does not exist: the write fails on the helper thread
    with pytest.raises(ResultsFileError, match=r"cannot write results to .*gone"):
        writer.close()
    writer.close()  # the failure is reported once
    direct = ResultsWriter(tmp_path / "gone" / "x.nc", background=False)
    with pytest.raises(ResultsFileError, match=r"cannot write results to .*gone"):
        direct.submit(sim)


def test_wear_rates_per_million_cycles() -> None:
    """Linear interpolation of V(N) from V(0) = 0, differenced per whole MC."""
    cycles = np.arange(1, 31) * 100_000  # 3 MC in 30 updates
    volume = 0.05 * np.sqrt(cycles / 1e6)  # mm^3: a falling rate
    rates = wear_rates_per_mc(cycles, volume)
    expected = [0.05 * (np.sqrt(k) - np.sqrt(k - 1)) for k in (1, 2, 3)]
    np.testing.assert_allclose(rates, expected, rtol=1e-12)
    assert wear_rates_per_mc([250_000, 500_000], [1.0, 2.0]) == []
    # updates that do not fall on whole MC: V(1 MC) interpolated between 0.75 and 1.5 MC
    np.testing.assert_allclose(wear_rates_per_mc([750_000, 1_500_000], [3.0, 6.0]), [4.0])


def test_report_of_a_short_run(finished: tuple[Simulation, Path]) -> None:
    sim, path = finished
    data = report_data(open_results(path))
    assert data["wear_rate_mm3_per_MC"] == [] and data["table"] == []
    assert data["volume_cup_mm3"] == pytest.approx(sim.history[-1].volume_cup_m3 * 1e9, rel=1e-12)
    assert data["max_depth_cup_um"] == pytest.approx(sim.history[-1].max_depth_cup_m * 1e6, rel=1e-12)
    assert data["volume_mismatch"] < 0.01
    assert data["cycles"] == UPDATES * INTERVAL and data["complete"] is True
    assert data["updates"] == UPDATES and data["update_interval"] == INTERVAL
    assert data["max_deposit_nm"] is None


def test_implicit_update_flattens_the_deposit_keeps_volumes_and_resumes(tmp_path: Path) -> None:
    """``update_scheme="implicit"`` (the default, hipwear.wear_update): the update adds less than DN times the
    periodic cycle's wear at its peak (the loaded spot unloads as it wears), the head receives the
    cup's volume (1 %), the scheme is stored in the file and a resume repeats the run."""
    law = WearLaw(update_interval=INTERVAL)
    assert law.update_scheme == "implicit"  # the default
    sim = Simulation(_params(), law, RunSettings(cycles=2 * INTERVAL, steps=STEPS))
    path = tmp_path / "implicit.nc"
    first = sim.step()
    write_results(sim, path)
    added = first.wear_depth_cup
    assert added.max() < INTERVAL * first.cycle_wear.cup.max()
    assert abs(first.volume_head_m3 - first.volume_cup_m3) < 0.01 * first.volume_cup_m3
    sim.step()
    resumed = load_simulation(path)
    assert resumed.wear.update_scheme == "implicit"
    resumed.run()
    assert_same_results(to_dataset(sim), to_dataset(resumed))
    assert report_data(open_results(path))["update_scheme"] == "implicit"


def test_a_file_without_update_scheme_resumes_explicitly(
    finished: tuple[Simulation, Path], tmp_path: Path
) -> None:
    """Results files written before the implicit update existed were run with the explicit one;
    their resume must keep it (the default changed)."""
    import json

    ds = open_results(finished[1].with_name("part.nc")).load()
    law = json.loads(ds.attrs["wear_law"])
    law.pop("update_scheme")
    ds.attrs["wear_law"] = json.dumps(law)
    old = tmp_path / "old.nc"
    ds.to_netcdf(old, engine="h5netcdf")
    assert load_simulation(old).wear.update_scheme == "explicit"
    assert load_simulation(finished[1]).wear.update_scheme == "implicit"


def test_a_wear_update_leaves_no_solver_to_the_cyclic_collector() -> None:
    """Reference counting alone frees every time step's Newton solver and preconditioners.

    What Python's cyclic collector has to find after a wear update (run with the collector off)
    holds no solver object: a reference cycle through a solver kept each step's factorisations
    alive until the collector happened to run (session 17: a 257-node wear update peaked at
    2.96 GB instead of 1.48 GB; docs/performance-log.md).
    """
    import gc

    sim = _simulation(2)
    sim.step()
    enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    gc.set_debug(gc.DEBUG_SAVEALL)
    try:
        sim.step()
        gc.collect()
        kinds = {type(obj).__name__ for obj in gc.garbage}
    finally:
        gc.set_debug(0)
        gc.garbage.clear()
        if enabled:
            gc.enable()
    held = kinds & {
        "NewtonSolver",
        "KeptPreconditioner",
        "Linearisation",
        "SchurPreconditioner",
        "SteadyProblem",
    }
    assert held == set()


def test_the_wear_gap_is_sampled_once_per_step_time_and_update() -> None:
    """The head sampling of the gap (d_c + d_h(Q^T r_hat)) is kept for the cycles of one update
    and redone after the geometry changes; the kept array is the fresh sampling, read-only."""
    sim = _simulation(2)
    gen = sim.snapshots()
    next(gen)
    t = float(sim.solver.times[3])
    gap = sim.solver.gap
    assert gap is not None
    first = gap(t)
    assert gap(t) is first and not first.flags.writeable
    np.testing.assert_array_equal(first, sim.state.depth_on_cup(sim.profile.rotation(t)))
    next(gen)
    after = gap(t)
    np.testing.assert_array_equal(after, sim.state.depth_on_cup(sim.profile.rotation(t)))
    assert float(np.max(after - first)) > 0.0  # the second update deepened the scar


def test_a_full_disk_for_the_history_maps_keeps_them_in_memory_and_the_run_goes_on(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """Where the temporary file cannot take an update's maps (a full disk) the run goes on with
    them in memory, with one warning (33 nodes, the limit lowered to 17); without a file at all
    likewise."""
    from hipwear.map_spill import MapSpill

    monkeypatch.setattr("hipwear.simulation.MEMORY_GRID_LIMIT", 17)
    monkeypatch.setattr("hipwear.cycle_worker.MEMORY_GRID_LIMIT", 17)
    keep = MapSpill.keep
    calls = [0]

    def keep_until_full(self: MapSpill, array: np.ndarray) -> np.ndarray:
        calls[0] += 1
        if calls[0] > 6:  # the second update's first map
            raise OSError(28, "No space left on device")
        return keep(self, array)

    monkeypatch.setattr(MapSpill, "keep", keep_until_full)
    sim = _simulation(2, split_cycle="off")
    with caplog.at_level("WARNING", logger="hipwear.simulation"):
        sim.run()
    first, second = sim.history
    assert isinstance(first.wear_depth_cup, np.memmap) and not isinstance(second.wear_depth_cup, np.memmap)
    assert sum("stay in memory from update 2" in r.getMessage() for r in caplog.records) == 1

    def no_file(*args: object, **kwargs: object) -> None:
        raise OSError(13, "Permission denied")

    monkeypatch.setattr("hipwear.map_spill.tempfile.TemporaryFile", no_file)
    assert _simulation(2, split_cycle="off")._spill is None


def test_above_the_memory_grid_limit_nothing_per_step_is_kept_and_the_results_are_the_same(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Above ``MEMORY_GRID_LIMIT`` (257 nodes) the simulation keeps neither the sliding speeds of
    the steps nor the sampled wear gaps (53 MB each at 257 nodes, session 34) and computes them
    when needed, and its snapshots' maps are memory maps of a temporary file
    (hipwear.map_spill): the same arithmetic, so the same volumes, maps and results file to the
    bit, and a resumed run keeps the file's maps there too (33 nodes with the limit lowered to
    17; the cycle unsplit in both, as above the limit)."""

    def run() -> Simulation:
        sim = _simulation(2, split_cycle="off")
        sim.run()
        return sim

    kept = run()
    assert kept._speeds is not None
    monkeypatch.setattr("hipwear.simulation.MEMORY_GRID_LIMIT", 17)
    monkeypatch.setattr("hipwear.cycle_worker.MEMORY_GRID_LIMIT", 17)
    lean = run()
    assert lean._speeds is None
    gap = lean.solver.gap
    assert gap is not None and not gap.keep  # type: ignore[attr-defined]
    t = float(lean.solver.times[3])
    assert gap(t) is not gap(t)  # sampled anew at every call
    np.testing.assert_array_equal(gap(t), kept.solver.gap(t))  # type: ignore[misc]

    def maps(snapshot: Snapshot) -> list[np.ndarray]:
        record, wear = snapshot.cycle, snapshot.cycle_wear
        return [
            snapshot.wear_depth_cup,
            snapshot.wear_depth_head,
            record.mean_pressure_pa,
            record.mean_film_m,
            wear.cup,
            wear.head,
        ]

    for a, b in zip(kept.history, lean.history, strict=True):
        assert (a.volume_cup_m3, a.volume_head_m3) == (b.volume_cup_m3, b.volume_head_m3)
        for x, y in zip(maps(a), maps(b), strict=True):
            assert not isinstance(x, np.memmap)
            assert isinstance(y, np.memmap) and not y.flags.writeable
            np.testing.assert_array_equal(x, y)
    for sim, name in ((kept, "kept.nc"), (lean, "lean.nc")):
        write_results(sim, tmp_path / name)
    assert_same_results(open_results(tmp_path / "kept.nc"), open_results(tmp_path / "lean.nc"), rtol=0.0)
    resumed = load_simulation(tmp_path / "lean.nc")
    assert resumed.file_history and all(
        isinstance(m, np.memmap) for snapshot in resumed.file_history for m in maps(snapshot)
    )
    for a, b in zip(kept.history, resumed.file_history, strict=True):
        for x, y in zip(maps(a)[:4], maps(b)[:4], strict=True):  # the file's maps (um / nm, back to SI)
            np.testing.assert_allclose(y, x, rtol=1e-15, atol=0.0)
