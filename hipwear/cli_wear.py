"""The wear commands of the ``hipwear`` command line: ``hipwear run`` and ``hipwear report``.

``run`` validates everything (parameters, gait, output file) before it computes or writes
anything; then it writes the results file after every geometry update (atomically,
:func:`hipwear.results.write_results`, appending the new update on a helper thread beside
the march: :class:`hipwear.results_writer.ResultsWriter`), so an interrupted run keeps all finished updates
and ``--resume`` continues it.  Exit codes as in :mod:`hipwear.cli` (2 bad input, 3 numerical
failure; 130 interrupted).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

from .errors import InvalidParameterError
from .params import HipParams, Numerics
from .presets import get_preset

__all__ = ["add_wear_commands"]

EXIT_INTERRUPTED = 130
_RUN_GRID = 65


def add_wear_commands(subparsers: Any, number: Any, integer: Any, add_preset: Any) -> None:
    """Add ``run`` and ``report`` to the ``hipwear`` sub-command parsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The parent parser's sub-parsers.
    number, integer : callable
        The command line's lenient number parsers (validation happens in the parameter classes).
    add_preset : callable
        Adds the ``--preset`` flag.
    """
    run = subparsers.add_parser(
        "run",
        help="wear of cup and head over millions of gait cycles, written to a netCDF results file",
        description="Film-dependent Archard wear over the gait cycle, accumulated on cup and head and "
        "fed back into the geometry every --update-interval cycles (model.md 7).",
    )
    add_preset(run)
    run.add_argument("--gait", default="prosim", metavar="{prosim,iso14242,PATH}", help="gait profile")
    run.add_argument(
        "--grid", type=integer, default=_RUN_GRID, metavar="N", help="nodes per side (default 65)"
    )
    run.add_argument(
        "--steps", type=integer, default=100, metavar="N", help="time steps per cycle (default 100)"
    )
    run.add_argument("--kernel", default=None, metavar="{layered,halfspace}", help="elastic kernel")
    run.add_argument(
        "--cycles",
        type=number,
        default=None,
        metavar="N",
        help="total cycles (15e6; --resume: the file's)",
    )
    run.add_argument(
        "--update-interval", type=number, default=1e5, metavar="N", help="cycles per geometry update (1e5)"
    )
    run.add_argument("--kw", type=number, default=None, metavar="MM3_PER_NM", help="k_w in mm^3/(N m)")
    run.add_argument("--power", type=number, default=None, metavar="A", help="film-factor power a (2.24)")
    run.add_argument(
        "--max-deposit",
        type=number,
        default=None,
        metavar="NM",
        help="largest wear depth per update in nm: shorter updates where DN would deposit more (off)",
    )
    run.add_argument(
        "--update",
        choices=("explicit", "implicit"),
        default=None,
        help="geometry update: implicit (elastic response, stable) or explicit (model.md W4) (implicit)",
    )
    run.add_argument("--out", required=True, metavar="FILE.nc", help="results file (netCDF)")
    run.add_argument("--resume", action="store_true", help="continue the run stored in --out")
    run.add_argument("--force", action="store_true", help="overwrite an existing --out")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(handler=_run_wear)

    report = subparsers.add_parser(
        "report",
        help="wear-rate table, volumes and depths of a results file",
        description="Wear rate per million cycles (paper Table 2 layout), volumes and maximum depths.",
    )
    report.add_argument(
        "paths", nargs="+", metavar="FILE.nc", help="results file(s) written by 'hipwear run'"
    )
    report.add_argument("--json", action="store_true", help="print one JSON object (one file only)")
    report.add_argument(
        "--plot",
        default=None,
        metavar="FIG.png",
        help="also save the wear curves of all files (png, svg, pdf)",
    )
    report.add_argument(
        "--against",
        choices=("cycles", "kwn"),
        default="cycles",
        help="x axis of --plot: cycles, or k_w N for the wear-coefficient scaling study (cycles)",
    )
    report.set_defaults(handler=_run_report)


def _wear_params(args: argparse.Namespace) -> tuple[HipParams, Any, Any]:
    from .wear_params import RunSettings, WearLaw

    try:
        params = get_preset(args.preset)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"--preset: {exc}") from None
    numerics = {"grid": args.grid} | ({"kernel": args.kernel} if args.kernel is not None else {})
    try:
        params = HipParams(
            geometry=params.geometry,
            material=params.material,
            lubricant=params.lubricant,
            numerics=Numerics(**{**params.numerics.to_dict(), **numerics}),
        )
    except ValueError as exc:
        raise InvalidParameterError(str(exc)) from None
    law: dict[str, Any] = {"update_interval": args.update_interval}
    if args.kw is not None:
        law["coefficient"] = args.kw
    if args.power is not None:
        law["power"] = args.power
    if args.max_deposit is not None:
        law["max_deposit"] = args.max_deposit
    if args.update is not None:
        law["update_scheme"] = args.update
    wear = WearLaw(**law)
    cycles = 15_000_000 if args.cycles is None else args.cycles
    settings = RunSettings(cycles=cycles, gait=str(args.gait), steps=args.steps)
    return params, wear, settings


class _Progress:
    """One-line progress bar on stderr: cycles done, current wear rate, ETA."""

    def __init__(self, total: int, done: int, quiet: bool) -> None:
        self.total, self.start_cycles, self.quiet = total, done, quiet
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()

    def show(self, cycles: int, rate: float, volume: float) -> None:
        if self.quiet:
            return
        elapsed = time.perf_counter() - self.t0
        done_here = cycles - self.start_cycles
        eta = elapsed / done_here * (self.total - cycles) if done_here > 0 else math.nan
        frac = cycles / self.total
        bar = "#" * int(20 * frac) + "." * (20 - int(20 * frac))
        eta_s = f"{eta / 60:.1f} min" if math.isfinite(eta) else "?"
        line = (
            f"[{bar}] {cycles:.3g}/{self.total:.3g} cycles ({100 * frac:.0f} %), "
            f"cup wear rate {rate:.4g} mm^3/MC, V_cup {volume:.4g} mm^3, ETA {eta_s}"
        )
        sys.stderr.write(("\r" + line) if self.tty else (line + "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if not self.quiet and self.tty:
            sys.stderr.write("\n")


def _run_wear(args: argparse.Namespace) -> int:
    from .results import check_writable, load_simulation
    from .results_writer import ResultsWriter
    from .simulation import Simulation

    if args.resume and args.force:
        raise InvalidParameterError(
            "--resume and --force exclude each other: continue the file or replace it"
        )
    if args.resume:
        sim = load_simulation(args.out, cycles=args.cycles)
        done = sim.file_history[-1]
        if done.cycles >= sim.settings.cycles:
            print(
                f"hipwear run: {args.out} is complete ({done.cycles:,} of {sim.settings.cycles:,} cycles); "
                "nothing to resume (raise --cycles to go on)"
            )
            return 0
        print(f"hipwear run: resuming {args.out} at {done.cycles:,} of {sim.settings.cycles:,} cycles")
        if len(sim.history) < len(sim.file_history):
            print(
                f"hipwear run: updates {len(sim.history) + 1}-{len(sim.file_history)} are repeated first "
                "(they shared stored preconditioners with the updates before; the file keeps them meanwhile)"
            )
    else:
        params, wear, settings = _wear_params(args)
        check_writable(args.out, force=args.force)
        from .gait import load_profile

        try:
            profile = load_profile(settings.gait)
        except InvalidParameterError as exc:
            raise InvalidParameterError(f"--gait: {exc}") from None
        sim = Simulation(params, wear, settings, profile=profile)
    progress = _Progress(sim.settings.cycles, sim.cycles, args.quiet)
    from .errors import SimulationError

    try:
        # each write on a helper thread, waited for at the end; a resumed run appends to its file
        with ResultsWriter(args.out, written=len(sim.file_history)) as writer:
            for snap in sim.snapshots():
                writer.submit(sim)  # nothing while the file holds the update already (a repeated one)
                progress.show(snap.cycles, snap.wear_rate_mm3_per_MC, snap.volume_cup_m3 * 1e9)
    except KeyboardInterrupt:
        progress.close()
        sys.stderr.write(
            f"hipwear run: interrupted at {sim.cycles:,} cycles; {args.out} holds every finished update "
            "(continue with --resume)\n"
        )
        return EXIT_INTERRUPTED
    except SimulationError as exc:
        progress.close()
        kept = f"{args.out} holds the {len(sim.history)} finished updates" if sim.history else "nothing saved"
        raise SimulationError(f"{exc} ({kept})", exc.result) from exc
    finally:
        sim.close()
    progress.close()
    last = sim.history[-1]
    print(
        f"hipwear run: {sim.cycles:,} cycles, V_cup {last.volume_cup_m3 * 1e9:.5g} mm^3, "
        f"V_head {last.volume_head_m3 * 1e9:.5g} mm^3, {last.seconds:.1f} s; results in {args.out}"
    )
    return 0


def _run_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .report import format_report, plot_wear_curves, report_data
    from .results import open_results

    if args.json and len(args.paths) > 1:
        raise InvalidParameterError(f"--json takes one results file, got {len(args.paths)}")
    if args.plot is not None and Path(args.plot).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise InvalidParameterError(f"--plot: {args.plot} must end in .png, .svg or .pdf")
    datasets = [open_results(path) for path in args.paths]
    for path, ds in zip(args.paths, datasets, strict=True):
        data = report_data(ds)
        if args.json:
            from .cli import _print_json

            _print_json(data)
        else:
            print(format_report(data, f"hipwear report: {path}"))
    if args.plot is not None:
        labels = [Path(p).stem for p in args.paths]
        plot_wear_curves(datasets, labels, args.plot, against=args.against)
        if not args.json:
            print(f"wear curves saved to {args.plot}")
    return 0
