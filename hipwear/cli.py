"""Command line of hipwear: ``hipwear steady``, ``dry``, ``cycle``, ``run`` and ``report``.

``run`` and ``report`` (wear over millions of cycles, results files) live in :mod:`hipwear.cli_wear`.

Every numeric flag is read as text and validated by the parameter classes of
:mod:`hipwear.params`, so a bad value gives the same message here as in the Python API.

Exit codes
----------
0
    Success.
1
    Unexpected failure (a bug: the traceback is shown), or a solver module that cannot be imported.
2
    Bad input: unknown flag, missing value, non-numeric, NaN or out-of-range value, unknown
    preset, kernel or scheme, inconsistent geometry.  One line on stderr, no traceback.
3
    Numerical failure: :class:`~hipwear.errors.ConvergenceError` or
    :class:`~hipwear.errors.FilmCollapseError`.  One line on stderr; with ``--json`` stdout
    also carries one JSON object ``{"error", "message", "exit_code"[, "result"]}``.

With ``--json`` stdout holds exactly one JSON object on one line; non-finite numbers are written
as ``null``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any, NoReturn

import numpy as np

from . import __version__
from .errors import ConvergenceError, InvalidParameterError
from .params import Geometry, HipParams, Numerics, OperatingPoint
from .presets import PRESETS, get_preset

__all__ = ["main"]

logger = logging.getLogger(__name__)

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_NUMERICAL = 3

_CYCLE_GRID = 65  # the cycle command's default grid: 100 steps per cycle at 129 nodes take minutes

# Parameter name -> command-line flag, to name the flag in error messages.
_FLAG_OF_PARAMETER = {
    "head_diameter": "--head-diameter",
    "diametral_clearance": "--clearance",
    "inclination": "--inclination",
    "grid": "--grid",
    "kernel": "--kernel",
    "wedge_scheme": "--wedge",
    "solver": "--solver",
    "load": "--load",
    "omega": "--omega",
    "n_steps": "--steps",
    "max_cycles": "--max-cycles",
    "steps": "--steps",
    "cycles": "--cycles",
    "coefficient": "--kw",
    "power": "--power",
    "update_interval": "--update-interval",
    "max_deposit": "--max-deposit",
    "update_scheme": "--update",
}


class _UsageError(Exception):
    """Raised by the parser instead of printing usage, so that main() prints one line."""

    def __init__(self, prog: str, message: str) -> None:
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line: ``<prog>: error: <message> (see <prog> --help)``."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(self.prog, message)


def _number(text: str) -> float | int | str:
    """Convert a flag's text to int or float; leave it as text when it is not a number.

    The parameter classes then reject the text with a message naming the parameter and its unit.
    """
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _integer(text: str) -> float | int | str:
    """Like :func:`_number`, but an integral float (``129.0``, ``1.29e2``) becomes an int."""
    value = _number(text)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _choices_of(cls: type[Any], name: str) -> list[str]:
    return [str(obj) for obj in cls.param[name].objects]


def _add_preset(sub: argparse.ArgumentParser) -> None:
    """Add the ``--preset`` flag shared by every subcommand."""
    sub.add_argument(
        "--preset",
        default="head28",
        metavar="{" + ",".join(PRESETS) + "}",
        help="bearing parameter set (default: %(default)s)",
    )


def _add_common(sub: argparse.ArgumentParser) -> None:
    """Add the flags shared by ``steady`` and ``dry``."""
    _add_preset(sub)
    sub.add_argument(
        "--load",
        type=_number,
        default=OperatingPoint.param["load"].default,
        metavar="N",
        help="vertical (+y) load on the head in N (default: %(default)s)",
    )
    sub.add_argument(
        "--kernel",
        default=None,
        metavar="{" + ",".join(_choices_of(Numerics, "kernel")) + "}",
        help="elastic kernel (default: the preset's, layered)",
    )
    sub.add_argument(
        "--grid",
        type=_integer,
        default=None,
        metavar="N",
        help="nodes per side, 2**k + 1 with 4 <= k <= 10 (default: the preset's, 129)",
    )
    sub.add_argument(
        "--inclination",
        type=_number,
        default=None,
        metavar="DEG",
        help="cup inclination from the load line in deg (default: the preset's, 45)",
    )
    sub.add_argument("--head-diameter", type=_number, default=None, metavar="MM", help="head diameter in mm")
    sub.add_argument(
        "--clearance", type=_number, default=None, metavar="UM", help="diametral clearance in um"
    )
    sub.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``hipwear`` command."""
    parser = _Parser(
        prog="hipwear",
        description="Wear of metal-on-metal hip replacements: EHL of the ball-in-socket joint over the "
        "gait cycle and film-dependent wear over millions of cycles.",
    )
    parser.add_argument("--version", action="version", version=f"hipwear {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log solver progress to stderr")
    subparsers = parser.add_subparsers(dest="command", metavar="{steady,dry,cycle,run,report}", required=True)

    steady = subparsers.add_parser(
        "steady",
        help="steady EHL film and pressure at one load and angular velocity",
        description="Steady elastohydrodynamic film of the bearing under a vertical load, the head "
        "rotating about the flexion-extension (x) axis.",
    )
    _add_common(steady)
    steady.add_argument(
        "--omega",
        type=_number,
        default=OperatingPoint.param["omega"].default,
        metavar="RAD_S",
        help="flexion-extension angular velocity about x in rad/s (default: %(default)s)",
    )
    steady.add_argument("--no-floor", action="store_true", help="switch off the 20 nm boundary-film floor")
    steady.add_argument(
        "--wedge",
        default=None,
        metavar="{" + ",".join(_choices_of(Numerics, "wedge_scheme")) + "}",
        help="upwinding of the wedge term (default: first_order, the reference discretisation)",
    )
    steady.add_argument(
        "--solver",
        default=None,
        metavar="{" + ",".join(_choices_of(Numerics, "solver")) + "}",
        help="steady solver: semismooth Newton, FAS multigrid, or auto (default: multigrid from 257 nodes)",
    )
    steady.set_defaults(handler=_run_steady)

    dry = subparsers.add_parser(
        "dry",
        help="dry (unlubricated) contact pressure: verification of the elastic kernels",
        description="Dry contact of head and cup under a vertical load, on the cup grid.",
    )
    _add_common(dry)
    dry.set_defaults(handler=_run_dry)

    cycle = subparsers.add_parser(
        "cycle",
        help="transient EHL over the gait cycle, repeated until periodic",
        description="Transient elastohydrodynamic film over a gait cycle (load and joint angles of a "
        "built-in profile or a CSV file), cycles repeated until the films are periodic.",
    )
    _add_preset(cycle)
    cycle.add_argument(
        "--gait",
        default="prosim",
        metavar="{prosim,iso14242,PATH}",
        help="gait profile: a built-in name or a CSV file (default: %(default)s)",
    )
    cycle.add_argument(
        "--grid",
        type=_integer,
        default=_CYCLE_GRID,
        metavar="N",
        help="nodes per side, 2**k + 1 with 4 <= k <= 10 (default: %(default)s)",
    )
    cycle.add_argument(
        "--steps",
        type=_integer,
        default=100,
        metavar="N",
        help="time steps per cycle, at least 8 (default: %(default)s)",
    )
    cycle.add_argument(
        "--kernel",
        default="layered",
        metavar="{" + ",".join(_choices_of(Numerics, "kernel")) + "}",
        help="elastic kernel (default: %(default)s)",
    )
    cycle.add_argument(
        "--max-cycles",
        type=_integer,
        default=5,
        metavar="N",
        help="cycles computed at most before giving up, at least 2 (default: %(default)s)",
    )
    cycle.add_argument(
        "--kinematics",
        default="exact",
        choices=["exact", "fixed_axes"],
        help="angular velocity from the joint angles (default: %(default)s)",
    )
    cycle.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    cycle.set_defaults(handler=_run_cycle)
    from .cli_wear import add_wear_commands

    add_wear_commands(subparsers, _number, _integer, _add_preset)
    return parser


def _bearing(args: argparse.Namespace) -> HipParams:
    """Build the validated parameter set: the preset with the flags' overrides."""
    try:
        params = get_preset(args.preset)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"--preset: {exc}") from None
    geometry_overrides = {
        key: value
        for key, value in (
            ("head_diameter", args.head_diameter),
            ("diametral_clearance", args.clearance),
            ("inclination", args.inclination),
        )
        if value is not None
    }
    numerics_overrides: dict[str, Any] = {
        key: value
        for key, value in (
            ("grid", args.grid),
            ("kernel", args.kernel),
            ("wedge_scheme", getattr(args, "wedge", None)),
            ("solver", getattr(args, "solver", None)),
        )
        if value is not None
    }
    if getattr(args, "no_floor", False):
        numerics_overrides["floor"] = False
    with _bad_input():
        geometry = Geometry(**{**params.geometry.to_dict(), **geometry_overrides})
        numerics = Numerics(**{**params.numerics.to_dict(), **numerics_overrides})
        return HipParams(
            geometry=geometry, material=params.material, lubricant=params.lubricant, numerics=numerics
        )


@contextlib.contextmanager
def _bad_input() -> Iterator[None]:
    """Treat any ValueError while building parameters as bad input (param's own checks included)."""
    try:
        yield
    except InvalidParameterError:
        raise
    except ValueError as exc:
        raise InvalidParameterError(str(exc)) from exc


def _jsonable(value: Any) -> Any:
    """Plain-JSON copy of ``value``: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(key): _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_json(data: dict[str, Any]) -> None:
    print(json.dumps(_jsonable(data), allow_nan=False))


def _fmt(value: Any, spec: str) -> str:
    if isinstance(value, (int, float)) and math.isfinite(value):
        return format(value, spec)
    return "n/a"


def _steady_summary(args: argparse.Namespace, params: HipParams, data: dict[str, Any]) -> str:
    g, n = params.geometry, params.numerics
    ecc = data.get("eccentricity_um") or [math.nan] * 3
    lines = [
        f"hipwear steady: {args.preset}, head {g.head_diameter:g} mm, "
        f"clearance {g.diametral_clearance:g} um, load {args.load:g} N, omega {args.omega:g} rad/s",
        f"  kernel {n.kernel}, grid {n.grid}, inclination {g.inclination:g} deg, "
        f"floor {'on' if n.floor else 'off'}, wedge {n.wedge_scheme}, solver {n.solver}",
        f"  minimum film     h_min = {_fmt(data.get('h_min_nm'), '.2f')} nm",
        f"  central film     h_c   = {_fmt(data.get('h_central_nm'), '.2f')} nm",
        f"  peak pressure    p_max = {_fmt(data.get('p_max_MPa'), '.2f')} MPa",
        "  eccentricity     e     = (" + ", ".join(_fmt(v, ".3f") for v in ecc) + ") um",
        f"  load error {_fmt(data.get('load_error'), '.1e')} (relative), "
        f"{_fmt(data.get('work_units'), '.1f')} work units, {_fmt(data.get('seconds'), '.2f')} s",
    ]
    floor_fraction = data.get("floor_fraction")
    if n.floor and isinstance(floor_fraction, (int, float)):
        lines.append(f"  boundary-film floor carries {_fmt(100 * floor_fraction, '.1f')} % of the load")
    if data.get("converged") is False:
        lines.append("  warning: not converged")
    return "\n".join(lines)


def _dry_summary(args: argparse.Namespace, params: HipParams, data: dict[str, Any]) -> str:
    g, n = params.geometry, params.numerics
    lines = [
        f"hipwear dry: {args.preset}, head {g.head_diameter:g} mm, "
        f"clearance {g.diametral_clearance:g} um, load {args.load:g} N",
        f"  kernel {n.kernel}, grid {n.grid}, inclination {g.inclination:g} deg",
        f"  contact half-angle = {_fmt(data.get('contact_half_angle_deg'), '.2f')} deg",
        f"  peak pressure      = {_fmt(data.get('p_max_MPa'), '.2f')} MPa",
    ]
    return "\n".join(lines)


def _run_steady(args: argparse.Namespace) -> int:
    params = _bearing(args)
    with _bad_input():
        point = OperatingPoint(load=args.load, omega=args.omega)
    from .ehl import solve_steady  # compiles numba kernels: only once the input is valid

    logger.info("steady solve: %s, %s", params.to_dict(), point.to_dict())
    result = solve_steady(params, point)
    data = result.to_json_dict()
    if args.json:
        _print_json(data)
    else:
        print(_steady_summary(args, params, _jsonable(data)))
    return EXIT_OK


def _run_dry(args: argparse.Namespace) -> int:
    params = _bearing(args)
    with _bad_input():
        load = OperatingPoint(load=args.load).load
    from .dry import solve_dry_grid  # compiles numba kernels: only once the input is valid

    logger.info("dry solve: %s, load %g N", params.to_dict(), load)
    result = solve_dry_grid(
        params.geometry,
        params.material,
        load,
        params.numerics.kernel,
        n=params.numerics.grid,
        inclination_rad=params.geometry.inclination_rad,
    )
    data = result.to_json_dict()
    if args.json:
        _print_json(data)
    else:
        print(_dry_summary(args, params, _jsonable(data)))
    return EXIT_OK


def _cycle_summary(args: argparse.Namespace, params: HipParams, data: dict[str, Any]) -> str:
    g, n = params.geometry, params.numerics
    h_min = [v for v in data.get("h_min_nm", []) if isinstance(v, (int, float))]
    h_c = [v for v in data.get("h_central_nm", []) if isinstance(v, (int, float))]
    p_max = [v for v in data.get("p_max_MPa", []) if isinstance(v, (int, float))]
    errors = [v for v in data.get("load_error", []) if isinstance(v, (int, float))]
    lines = [
        f"hipwear cycle: {args.preset}, head {g.head_diameter:g} mm, clearance {g.diametral_clearance:g} um, "
        f"gait {data.get('profile')}, {data.get('n_steps')} steps",
        f"  kernel {n.kernel}, grid {n.grid}, inclination {g.inclination:g} deg, "
        f"floor {'on' if n.floor else 'off'}, kinematics {args.kinematics}",
        f"  periodic after {data.get('cycles_to_periodic')} cycles",
        f"  minimum film     h_min = {_fmt(min(h_min, default=math.nan), '.2f')} to "
        f"{_fmt(max(h_min, default=math.nan), '.2f')} nm",
        f"  central film     h_c   = {_fmt(min(h_c, default=math.nan), '.2f')} to "
        f"{_fmt(max(h_c, default=math.nan), '.2f')} nm",
        f"  mean central film {_fmt(data.get('mean_h_central_nm'), '.2f')} nm over the cycle, "
        f"{_fmt(data.get('mean_h_central_stance_nm'), '.2f')} nm over the stance (t <= 0.6 s)",
        f"  peak pressure    p_max = {_fmt(max(p_max, default=math.nan), '.2f')} MPa",
        f"  largest load error {_fmt(max(errors, default=math.nan), '.1e')} (relative), "
        f"{_fmt(data.get('seconds'), '.2f')} s",
    ]
    return "\n".join(lines)


def _run_cycle(args: argparse.Namespace) -> int:
    try:
        params = get_preset(args.preset)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"--preset: {exc}") from None
    with _bad_input():
        numerics = Numerics(**{**params.numerics.to_dict(), "grid": args.grid, "kernel": args.kernel})
        params = HipParams(
            geometry=params.geometry, material=params.material, lubricant=params.lubricant, numerics=numerics
        )
    for name, value, low in (("n_steps", args.steps, 8), ("max_cycles", args.max_cycles, 2)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InvalidParameterError(f"{name} = {value!r} must be an integer >= {low}")
    from .gait import load_profile

    try:
        profile = load_profile(args.gait)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"--gait: {exc}") from None
    from .transient import CycleSolver  # compiles numba kernels: only once the input is valid

    logger.info("cycle: %s, gait %s, %d steps", params.to_dict(), profile.name, args.steps)
    solver = CycleSolver(params, profile, args.steps, args.kinematics, max_cycles=args.max_cycles)
    data = solver.run().to_json_dict()
    if args.json:
        _print_json(data)
    else:
        print(_cycle_summary(args, params, _jsonable(data)))
    return EXIT_OK


def _with_flag(message: str) -> str:
    """Prefix a parameter-class message with the flag that set the parameter it names."""
    first = message.split(" ", 1)[0]
    flag = _FLAG_OF_PARAMETER.get(first)
    return f"{flag}: {message}" if flag else message


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``hipwear`` command; return the exit code (see the module docstring)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        sys.stderr.write(f"{exc.prog}: error: {_one_line(str(exc))} (see '{exc.prog} --help')\n")
        return EXIT_BAD_INPUT
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s", stream=sys.stderr)
    handler: Callable[[argparse.Namespace], int] = args.handler
    prog = f"hipwear {args.command}"
    try:
        return handler(args)
    except InvalidParameterError as exc:
        sys.stderr.write(f"{prog}: error: {_one_line(_with_flag(str(exc)))}\n")
        return EXIT_BAD_INPUT
    except ConvergenceError as exc:  # FilmCollapseError included
        kind = type(exc).__name__
        sys.stderr.write(f"{prog}: {kind}: {_one_line(str(exc))}\n")
        if getattr(args, "json", False):
            record: dict[str, Any] = {"error": kind, "message": str(exc), "exit_code": EXIT_NUMERICAL}
            to_json = getattr(exc.result, "to_json_dict", None)
            if callable(to_json):
                record["result"] = to_json()
            _print_json(record)
        return EXIT_NUMERICAL
    except ModuleNotFoundError as exc:
        if not (exc.name or "").startswith("hipwear"):
            raise
        sys.stderr.write(f"{prog}: error: this solver is not available in this build ({exc})\n")
        return EXIT_FAILURE
    except BrokenPipeError:
        # the reader of stdout went away (``hipwear report f.nc | head``): stop quietly, as Unix
        # tools do, and keep Python from complaining again when it flushes stdout at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
