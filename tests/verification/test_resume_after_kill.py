"""Issue 4 acceptance 5: a run killed with SIGKILL and resumed equals an uninterrupted run.

The run is a real ``hipwear run`` process (33 nodes, 10 steps per cycle, 20 updates of 1e4
cycles: small, so the test takes about a minute).  It is killed as soon as its results file
holds three updates or more and its restart state is inside a preconditioner lineage (from the
third update on these updates take one cycle each, but for the fifth, and keep the
preconditioners of the one before: :mod:`hipwear.simulation`); the file must still be
readable, and ``--resume`` (which repeats the updates since the lineage's start, the file's
``restart_update``) must end with the same results as an uninterrupted run to a relative 1e-9
(the restart state is stored in full precision; the remaining differences are unit-conversion
rounding, ~1e-16).  Once with the split passes'
second halves in this process, once in a worker process (``HIPWEAR_PROCESSES``, forced at 33
nodes, :mod:`hipwear.cycle_worker`): the killed run's worker must end by itself.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hipwear.errors import ResultsFileError
from hipwear.results import open_results
from tests.results_compare import assert_same_results

FLAGS = [
    "--preset", "head28", "--grid", "33", "--steps", "10", "--cycles", "2e5",
    "--update-interval", "1e4", "--quiet",
]  # fmt: skip


def _run(out: Path, *extra: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "hipwear", "run", *FLAGS, "--out", str(out), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _children(pid: int) -> list[int]:
    """Return the processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _kill_inside_a_lineage(killed: Path, least: int, processes: str) -> Any:
    """Start a run, SIGKILL it once its file holds ``least`` updates inside a lineage; return the file."""
    proc = _run(killed)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if killed.exists():
            ds = open_results(killed)
            if ds.sizes["cycle"] >= least and int(ds["restart_update"]) < ds.sizes["cycle"]:
                break
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        time.sleep(0.01)
    workers = _children(proc.pid)
    assert len(workers) == (1 if processes == "2" else 0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 30
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "the killed run's worker process is still running"
    try:
        return open_results(killed)
    except ResultsFileError as exc:  # pragma: no cover - the failure this test exists for
        pytest.fail(f"results file unreadable after SIGKILL: {exc}")


@pytest.mark.slow
@pytest.mark.parametrize("processes", ["1", "2"])
def test_sigkill_then_resume_equals_uninterrupted(
    tmp_path: Path, processes: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HIPWEAR_PROCESSES", processes)
    full = tmp_path / "full.nc"
    killed = tmp_path / "killed.nc"
    # killed inside a lineage: the results file is written beside the march, so the update after
    # the one seen may be written before the kill lands and start a new lineage (update 5 takes
    # two cycles); then the run is started again and killed later
    for least in (3, 6, 9):
        killed.unlink(missing_ok=True)
        partial = _kill_inside_a_lineage(killed, least, processes)
        done = partial.sizes["cycle"]
        assert least <= done < 20, "the run was not interrupted"
        if int(partial["restart_update"]) < done:
            break
    assert int(partial["restart_update"]) < done, "killed inside a lineage: the resume repeats updates"

    resumed = subprocess.run(
        [sys.executable, "-m", "hipwear", "run", "--out", str(killed), "--resume", "--quiet"],
        capture_output=True,
        check=False,
    )
    assert resumed.returncode == 0, resumed.stderr.decode()
    uninterrupted = _run(full)
    assert uninterrupted.wait() == 0, uninterrupted.stderr.read().decode() if uninterrupted.stderr else ""

    a, b = open_results(full), open_results(killed)
    assert list(b["cycles"].values) == list(a["cycles"].values) == list(range(10_000, 200_001, 10_000))
    assert_same_results(a, b)
    assert not list(tmp_path.glob(".*.tmp")), "temporary file left behind"
