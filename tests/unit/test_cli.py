"""The ``hipwear`` command line: argument handling, error paths, JSON contract.

The steady solver is replaced by a fake module (``sys.modules['hipwear.ehl']``): these tests check
the command line, not the physics.  The dry command runs the real solver where it is available.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import types
from typing import Any

import pytest

import hipwear
from hipwear.cli import main
from hipwear.errors import ConvergenceError, FilmCollapseError, InvalidParameterError
from hipwear.params import Geometry, HipParams, OperatingPoint

STEADY_KEYS = {
    "h_min_nm",
    "h_central_nm",
    "p_max_MPa",
    "eccentricity_um",
    "load_error",
    "grid",
    "work_units",
    "seconds",
}


class FakeSteadyResult:
    def __init__(self, params: HipParams, point: OperatingPoint, h_min_nm: float = 6.0) -> None:
        self.params = params
        self.point = point
        self.h_min_nm = h_min_nm

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "h_min_nm": self.h_min_nm,
            "h_central_nm": 30.6,
            "p_max_MPa": 49.1,
            "eccentricity_um": [0.0, 23.63, 0.1],
            "load_error": 1e-7,
            "grid": self.params.numerics.grid,
            "work_units": 12.5,
            "seconds": 0.8,
            "converged": True,
            "floor_fraction": 0.0,
            "kernel": self.params.numerics.kernel,
        }


class FakeSolver:
    """Stands in for ``hipwear.ehl.solve_steady``; records its calls, may raise."""

    def __init__(self) -> None:
        self.calls: list[tuple[HipParams, OperatingPoint]] = []
        self.error: Exception | None = None
        self.h_min_nm = 6.0

    def __call__(self, params: HipParams, point: OperatingPoint) -> FakeSteadyResult:
        self.calls.append((params, point))
        if self.error is not None:
            raise self.error
        return FakeSteadyResult(params, point, self.h_min_nm)


@pytest.fixture
def solver(monkeypatch: pytest.MonkeyPatch) -> FakeSolver:
    fake = FakeSolver()
    module = types.ModuleType("hipwear.ehl")
    module.solve_steady = fake  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "hipwear.ehl", module)
    return fake


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- success


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--version")
    assert code == 0
    assert out.strip() == f"hipwear {hipwear.__version__}" == "hipwear 0.1.0"


def test_help_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "steady", "--help")
    assert code == 0
    for flag in ("--preset", "--load", "--omega", "--kernel", "--grid", "--inclination", "--no-floor"):
        assert flag in out
    for flag in ("--head-diameter", "--clearance", "--wedge", "--json"):
        assert flag in out


def test_steady_json_contract(solver: FakeSolver, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "steady", "--preset", "head28", "--load", "3000", "--omega", "2.0", "--json")
    assert code == 0, err
    assert err == ""
    assert len(out.strip().splitlines()) == 1, "one JSON object on one line"
    data = json.loads(out)
    assert STEADY_KEYS <= set(data)
    assert len(data["eccentricity_um"]) == 3
    ((params, point),) = solver.calls
    assert (point.load, point.omega) == (3000.0, 2.0)
    assert params.to_dict() == hipwear.get_preset("head28").to_dict()


def test_steady_flags_reach_the_parameters(solver: FakeSolver, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "steady", "--preset", "head28", "--load", "2000", "--omega", "-1.5", "--kernel", "halfspace",
        "--grid", "65", "--inclination", "0", "--no-floor", "--head-diameter", "36", "--clearance", "50",
        "--wedge", "first_order", "--solver", "multigrid", "--json",
    ]  # fmt: skip
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    ((params, point),) = solver.calls
    g, n = params.geometry, params.numerics
    assert (g.head_diameter, g.diametral_clearance, g.inclination) == (36.0, 50.0, 0.0)
    assert (n.kernel, n.grid, n.floor, n.wedge_scheme) == ("halfspace", 65, False, "first_order")
    assert n.solver == "multigrid"
    assert (point.load, point.omega) == (2000.0, -1.5)
    assert params.material.to_dict() == hipwear.get_preset("head28").material.to_dict()


def test_steady_defaults_come_from_preset_and_operating_point(
    solver: FakeSolver, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(capsys, "steady", "--preset", "head36", "--json")
    assert code == 0, err
    ((params, point),) = solver.calls
    assert params.to_dict() == hipwear.get_preset("head36").to_dict()
    assert (point.load, point.omega) == (OperatingPoint().load, OperatingPoint().omega)


def test_grid_given_as_integral_float(solver: FakeSolver, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "steady", "--grid", "129.0", "--json")
    assert code == 0, err
    assert solver.calls[0][0].numerics.grid == 129


def test_steady_summary(solver: FakeSolver, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "steady", "--load", "3000", "--omega", "2")
    assert code == 0, err
    assert "h_min = 6.00 nm" in out
    assert "h_c   = 30.60 nm" in out
    assert "p_max = 49.10 MPa" in out
    assert "(0.000, 23.630, 0.100) um" in out
    assert "3000 N" in out and "2 rad/s" in out
    assert 4 <= len(out.strip().splitlines()) <= 12


def test_non_finite_results_become_null(solver: FakeSolver, capsys: pytest.CaptureFixture[str]) -> None:
    solver.h_min_nm = math.nan
    code, out, _ = run(capsys, "steady", "--json")
    assert code == 0
    assert "NaN" not in out
    assert json.loads(out)["h_min_nm"] is None
    code, out, _ = run(capsys, "steady")
    assert "h_min = n/a nm" in out


# ---------------------------------------------------------------- bad input: exit 2, one line

# (argv, substrings the one stderr line must contain: the parameter and its valid range)
BAD_INPUT = [
    (["steady", "--load", "abc"], ["--load", "load", "number", "N"]),
    (["steady", "--load", "nan"], ["--load", "load", "1 to 20000 N"]),
    (["steady", "--load", "inf"], ["load", "1 to 20000 N"]),
    (["steady", "--load", "-5"], ["load", "1 to 20000 N"]),
    (["steady", "--load", "0"], ["load", "1 to 20000 N"]),
    (["steady", "--load", "1e9"], ["load", "1 to 20000 N"]),
    (["steady", "--omega", "0"], ["--omega", "omega", "-50 to 50 rad/s"]),
    (["steady", "--omega", "nan"], ["omega", "-50 to 50 rad/s"]),
    (["steady", "--omega", "fast"], ["omega", "rad/s"]),
    (
        ["steady", "--clearance", "-5"],
        ["--clearance", "diametral_clearance", "larger than the cup", "1 to 1000 um"],
    ),
    (["steady", "--clearance", "0"], ["diametral_clearance", "larger than the cup"]),
    (["steady", "--head-diameter", "10", "--clearance", "1000"], ["diametral_clearance", "10 mm"]),
    (["steady", "--head-diameter", "200"], ["--head-diameter", "head_diameter", "10 to 80 mm"]),
    (["steady", "--head-diameter", "x"], ["head_diameter", "mm"]),
    (["steady", "--inclination", "95"], ["--inclination", "inclination", "0 to 80 deg"]),
    (["steady", "--grid", "100"], ["--grid", "grid", "2**k + 1", "17, 33, 65, 129, 257, 513, 1025"]),
    (["steady", "--grid", "128"], ["grid", "2**k + 1"]),
    (["steady", "--grid", "9"], ["grid", "17 to 1025"]),
    (["steady", "--grid", "129.5"], ["grid", "integer"]),
    (["steady", "--grid", "abc"], ["grid", "number"]),
    (["steady", "--preset", "head99"], ["--preset", "head99", "head28, head36"]),
    (["steady", "--kernel", "boussinesq"], ["--kernel", "kernel", "layered, halfspace"]),
    (
        ["steady", "--wedge", "third_order"],
        ["--wedge", "wedge_scheme", "first_order, second_order_limited, second_order"],
    ),
    (["steady", "--solver", "fas"], ["--solver", "solver", "auto, newton, multigrid"]),
    (["steady", "--load", "nan", "--json"], ["load", "1 to 20000 N"]),
    (["dry", "--load", "nan"], ["load", "1 to 20000 N"]),
    (["dry", "--kernel", "fem"], ["kernel", "layered, halfspace"]),
    (["dry", "--grid", "100"], ["grid", "2**k + 1"]),
    (["dry", "--clearance", "-40"], ["diametral_clearance", "larger than the cup"]),
    (["dry", "--preset", "nope"], ["preset", "head28, head36"]),
    # argparse's own errors, kept to one line
    (["steady", "--bogus"], ["--bogus"]),
    (["steady", "--load"], ["--load", "expected one argument"]),
    (["steady", "--no-floor=yes"], ["--no-floor"]),
    (["dry", "--omega", "2"], ["--omega"]),
    (["wear"], ["wear", "steady", "dry"]),
    ([], ["steady", "dry"]),
]


@pytest.mark.parametrize(("argv", "expected"), BAD_INPUT, ids=[" ".join(a) or "<none>" for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_one_line(
    solver: FakeSolver, capsys: pytest.CaptureFixture[str], argv: list[str], expected: list[str]
) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == "", "nothing on stdout for bad input, --json included"
    assert len(err.splitlines()) == 1, err
    assert err.startswith("hipwear") and ": error: " in err
    assert "Traceback" not in err
    for text in expected:
        assert text in err, (text, err)
    assert solver.calls == [], "the solver must not run on bad input"


@pytest.mark.parametrize(
    ("argv", "build"),
    [
        (["steady", "--load", "nan"], lambda: OperatingPoint(load=math.nan)),
        (["steady", "--load", "abc"], lambda: OperatingPoint(load="abc")),
        (["steady", "--omega", "0"], lambda: OperatingPoint(omega=0)),
        (["steady", "--clearance", "-5"], lambda: Geometry(diametral_clearance=-5)),
        (["steady", "--preset", "head99"], lambda: hipwear.get_preset("head99")),
    ],
)
def test_cli_message_is_the_python_api_message(
    solver: FakeSolver, capsys: pytest.CaptureFixture[str], argv: list[str], build: Any
) -> None:
    with pytest.raises(ValueError) as info:
        build()
    assert isinstance(info.value, InvalidParameterError)
    _, _, err = run(capsys, *argv)
    assert str(info.value) in err


# ---------------------------------------------------------------- numerical failure: exit 3


@pytest.mark.parametrize("error_class", [ConvergenceError, FilmCollapseError])
def test_numerical_failure_exits_3(
    solver: FakeSolver, capsys: pytest.CaptureFixture[str], error_class: type[ConvergenceError]
) -> None:
    solver.error = error_class("film reached zero at 129 nodes\nwithout the floor")
    code, out, err = run(capsys, "steady", "--no-floor")
    assert code == 3
    assert out == ""
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert error_class.__name__ in err and "film reached zero" in err


def test_numerical_failure_with_json_prints_an_error_record(
    solver: FakeSolver, capsys: pytest.CaptureFixture[str]
) -> None:
    params, point = hipwear.get_preset("head28"), OperatingPoint()
    solver.error = FilmCollapseError("film reached zero", result=FakeSteadyResult(params, point, 0.0))
    code, out, err = run(capsys, "steady", "--no-floor", "--json")
    assert code == 3
    assert len(err.splitlines()) == 1
    record = json.loads(out)
    assert record["error"] == "FilmCollapseError"
    assert record["exit_code"] == 3
    assert record["message"] == "film reached zero"
    assert STEADY_KEYS <= set(record["result"])


def test_missing_solver_module_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "hipwear.ehl", None)
    code, out, err = run(capsys, "steady", "--json")
    assert code == 1
    assert out == "" and len(err.splitlines()) == 1 and "hipwear.ehl" in err


# ---------------------------------------------------------------- real process


def test_module_entry_point_bad_input() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hipwear", "steady", "--load", "nan", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "load" in proc.stderr and "1 to 20000 N" in proc.stderr


def test_module_entry_point_version() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hipwear", "--version"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "hipwear 0.1.0"


def test_import_hipwear_is_light() -> None:
    """``import hipwear`` (and so ``hipwear --help``) loads no numba, solver or dashboard module."""
    code = (
        "import sys, hipwear, hipwear.cli; "
        "heavy = [m for m in ('numba', 'hipwear.ehl', 'hipwear.dry', 'panel', 'bokeh', 'holoviews') "
        "if m in sys.modules]; print(heavy)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_public_api() -> None:
    for name in ("get_preset", "PRESETS", "HipParams", "Geometry", "Material", "Lubricant", "Numerics"):
        assert name in hipwear.__all__ and hasattr(hipwear, name)
    for name in ("OperatingPoint", "CupGrid", "errors", "__version__"):
        assert name in hipwear.__all__ and hasattr(hipwear, name)
    for name in ("solve_steady", "SteadyResult", "solve_dry_grid", "solve_dry_axisymmetric"):
        assert name in hipwear.__all__
    assert hipwear.errors.InvalidParameterError is InvalidParameterError
    with pytest.raises(AttributeError):
        _ = hipwear.no_such_name


# ---------------------------------------------------------------- dry, real solver


def test_dry_json_with_the_real_solver(capsys: pytest.CaptureFixture[str]) -> None:
    """Keys and a plausibility band only: the 2 % and 0.5 deg checks live in tests/verification.

    Band: model.md 10.7 gives p_max = 44.67 MPa (Head 28, layered, 3 kN, 129 nodes); 10 % admits any
    correct discretisation at 129 nodes while still catching unit errors (factors of 1e3, 2, pi).
    """
    pytest.importorskip("hipwear.dry")
    code, out, err = run(
        capsys, "dry", "--preset", "head28", "--load", "3000", "--kernel", "layered", "--json"
    )
    assert code == 0, err
    data = json.loads(out)
    assert {"contact_half_angle_deg", "p_max_MPa"} <= set(data)
    assert data["p_max_MPa"] == pytest.approx(44.67, rel=0.10)
    assert 5.0 < data["contact_half_angle_deg"] < 45.0
    code, out, err = run(capsys, "dry", "--preset", "head28", "--load", "3000", "--kernel", "layered")
    assert code == 0, err
    assert "MPa" in out and "deg" in out
