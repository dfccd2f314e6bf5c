"""``hipwear run`` and ``hipwear report``: bad input, overwrite rules, JSON contract, resume (issue 4)."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from hipwear.cli import main
from hipwear.results import open_results

REPORT_KEYS = {
    "wear_rate_mm3_per_MC",
    "volume_cup_mm3",
    "volume_head_mm3",
    "max_depth_cup_um",
    "max_depth_head_um",
    "seconds",
}
SMALL = ["--preset", "head28", "--grid", "33", "--steps", "10", "--update-interval", "1e5", "--quiet"]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--kw", "0"], "--kw: coefficient = 0"),
        (["--kw=-1e-9"], "--kw: coefficient = -1e-09"),
        (["--cycles", "5e4"], "--cycles: cycles = 50000 is smaller than the update interval 100000"),
        (["--gait", "walking"], "--gait: gait profile 'walking'"),
        (["--grid", "60"], "--grid: grid = 60"),
        (["--cycles", "nan"], "--cycles: cycles must be a finite number"),
        (["--update-interval", "0"], "--update-interval: update_interval = 0"),
        (["--power", "9"], "--power: power = 9"),
        (
            ["--max-deposit", "0"],
            "--max-deposit: max_deposit = 0 nm is out of range: valid range 0.1 to 10000 nm",
        ),
        (["--update", "sideways"], "--update: invalid choice: 'sideways'"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(
    flags: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.nc"
    assert main(["run", "--preset", "head28", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_output_rules(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    existing = tmp_path / "old.nc"
    existing.write_bytes(b"keep")
    assert main(["run", "--out", str(existing)]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert existing.read_bytes() == b"keep"
    assert main(["run", "--out", str(tmp_path / "no" / "x.nc")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", "--out", str(existing), "--resume", "--force"]) == 2
    assert main(["run", "--out", str(tmp_path / "none.nc"), "--resume"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["report", str(existing)]) == 2
    assert "cannot read results file" in capsys.readouterr().err


def test_run_report_and_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "h28.nc"
    assert main(["run", *SMALL, "--cycles", "2e5", "--out", str(out)]) == 0
    assert "200,000 cycles" in capsys.readouterr().out
    assert open_results(out).sizes["cycle"] == 2
    assert main(["report", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert REPORT_KEYS <= data.keys()
    assert data["updates"] == 2 and data["update_interval"] == 100_000 and data["max_deposit_nm"] is None
    # a reader that is gone before the report is written (``hipwear report f.nc | true``, as
    # when ``| head`` has read enough): no traceback, exit 0
    piped = subprocess.run(
        [
            "bash",
            "-c",
            f"{shlex.quote(sys.executable)} -m hipwear report {shlex.quote(str(out))} | true; "
            "echo ${PIPESTATUS[0]}",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert "Traceback" not in piped.stderr and piped.stdout.strip() == "0", piped.stderr
    assert data["wear_rate_mm3_per_MC"] == []  # shorter than one MC
    assert abs(data["volume_cup_mm3"] - data["volume_head_mm3"]) < 0.01 * data["volume_cup_mm3"]
    # continue the finished run to 3e5 cycles
    assert main(["run", "--out", str(out), "--resume", "--cycles", "3e5", "--quiet"]) == 0
    assert "resuming" in capsys.readouterr().out
    ds = open_results(out)
    assert list(ds["cycles"].values) == [100_000, 200_000, 300_000]
    assert ds["volume_cup"].values[2] > ds["volume_cup"].values[1] > 0
    assert main(["report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "300,000 cycles (complete)" in text and "max depth" in text
    # a complete file: nothing to resume, the file untouched
    written = out.stat().st_mtime_ns
    assert main(["run", "--out", str(out), "--resume", "--quiet"]) == 0
    assert "is complete" in capsys.readouterr().out and out.stat().st_mtime_ns == written
    figure = tmp_path / "curves.png"
    assert main(["report", str(out), str(out), "--plot", str(figure)]) == 0
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    scaling = tmp_path / "scaling.svg"  # model.md 10.3: volumes and depths against k_w N
    assert main(["report", str(out), "--plot", str(scaling), "--against", "kwn"]) == 0
    assert scaling.read_text().lstrip().startswith("<?xml")
    assert main(["report", str(out), "--plot", str(scaling), "--against", "time"]) == 2
    assert main(["report", str(out), str(out), "--json"]) == 2
    assert "--json takes one results file" in capsys.readouterr().err
    assert main(["report", str(out), "--plot", str(tmp_path / "curves.txt")]) == 2


def test_update_flag_selects_the_scheme(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--update explicit`` runs the paper's W4 update and the file and report say so."""
    out = tmp_path / "explicit.nc"
    assert main(["run", *SMALL, "--cycles", "1e5", "--update", "explicit", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["report", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["update_scheme"] == "explicit"
    assert main(["report", str(out)]) == 0
    assert "explicit geometry updates" in capsys.readouterr().out
