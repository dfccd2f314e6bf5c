"""Issue 4 acceptance 5: a run killed with SIGKILL and resumed equals an uninterrupted run.

The run is a real ``hipwear run`` process (33 nodes, 10 steps per cycle, 4 updates of 1e5
cycles: small, so the test takes about a minute).  It is killed as soon as its results file
holds one update, i.e. while it computes the second; the file must still be readable, and
``--resume`` must end with the same results as an uninterrupted run to a relative 1e-9 (the
restart state is stored in full precision; the remaining differences are unit-conversion
rounding, ~1e-16).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hipwear.errors import ResultsFileError
from hipwear.results import open_results
from tests.results_compare import assert_same_results

FLAGS = [
    "--preset", "head28", "--grid", "33", "--steps", "10", "--cycles", "4e5",
    "--update-interval", "1e5", "--quiet",
]  # fmt: skip


def _run(out: Path, *extra: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "hipwear", "run", *FLAGS, "--out", str(out), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(tmp_path: Path) -> None:
    full = tmp_path / "full.nc"
    killed = tmp_path / "killed.nc"
    proc = _run(killed)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if killed.exists():
            break
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    try:
        partial = open_results(killed)
    except ResultsFileError as exc:  # pragma: no cover - the failure this test exists for
        pytest.fail(f"results file unreadable after SIGKILL: {exc}")
    done = partial.sizes["cycle"]
    assert 0 < done < 4, "the run was not interrupted"

    resumed = subprocess.run(
        [sys.executable, "-m", "hipwear", "run", "--out", str(killed), "--resume", "--quiet"],
        capture_output=True,
        check=False,
    )
    assert resumed.returncode == 0, resumed.stderr.decode()
    uninterrupted = _run(full)
    assert uninterrupted.wait() == 0, uninterrupted.stderr.read().decode() if uninterrupted.stderr else ""

    a, b = open_results(full), open_results(killed)
    assert list(b["cycles"].values) == list(a["cycles"].values) == [100_000, 200_000, 300_000, 400_000]
    assert_same_results(a, b)
    assert not list(tmp_path.glob(".*.tmp")), "temporary file left behind"
