"""Results files: a wear simulation as an ``xarray.Dataset`` in netCDF (design.md; issue 4).

Layout (schema version :data:`SCHEMA_VERSION`; units in each variable's ``units`` attribute):

* dims ``cycle`` (one entry per geometry update; coordinate ``cycles``, cycles run), ``step``
  (coordinate ``t``, s), ``theta``, ``phi`` (cup grid, deg), ``theta_head``, ``phi_head``
  (head grid, deg), ``component`` (x, y, z of the cup frame);
* over ``cycle``: ``volume_cup``, ``volume_head`` (mm^3), ``max_depth_cup``, ``max_depth_head``
  (um), ``wear_rate_cup``, ``wear_rate_head`` (mm^3 per million cycles, of the periodic cycle),
  ``interval``, ``cycles_solved``, ``periodicity_change``, ``seconds``;
* maps over ``cycle``: ``wear_depth_cup`` (um, theta x phi), ``wear_depth_head`` (um,
  theta_head x phi_head), and the periodic cycle's time averages ``mean_pressure`` (MPa) and
  ``mean_film`` (nm);
* over (``cycle``, ``step``): ``h_min``, ``h_central`` (nm), ``p_max`` (MPa), ``load_error``,
  ``floor_fraction``, ``iterations``, and ``eccentricity`` (um, with ``component``);
* ``restart_*``: the state a resumed run starts from, in SI units and full precision, so that
  ``--resume`` repeats an uninterrupted run exactly: the state after update ``restart_update``
  (the start of the current preconditioner lineage, :mod:`hipwear.simulation`; the updates
  after it are repeated on resume, as they reused that lineage's preconditioners; schema 1
  files hold the state after their last update) and ``restart_prior_*``, from the second
  update on: what the extrapolated warm start reads of the update before,
  :meth:`hipwear.simulation.Simulation.warm_start` (a file without them resumes with the plain
  warm start for one update), and from the fourth ``restart_prior_earlier_split_films`` (dim
  ``earlier_update``), the split films of the updates before that, which
  :meth:`~hipwear.simulation.Simulation.split_film` fits (a file without them resumes with the
  linear prediction for two updates; the split films' attribute ``step`` names the step they are
  of, and a file whose split films are of another step resumes without them for one update;
  without the attribute, files before session 36, they are taken as of the split's own step);
  ``gait_table``: the gait profile used;
* attributes: ``schema_version``, ``hipwear_version``, the parameter sets as JSON (``params``,
  ``wear_law``, ``settings``), ``gait_name``, ``complete``, ``seconds``.

The cycle-``k`` films and pressures are those of the periodic cycle whose wear the update to
``cycles[k]`` added (geometry of update ``k - 1``; unworn for ``k = 0``), see
:mod:`hipwear.simulation`.  Files are written to a temporary file in the same folder and renamed
over the target (:func:`write_results`), so a killed run leaves the previous complete file;
a running simulation's file is a copy of the last one with the new update appended along
``cycle``, an unlimited dimension (:func:`commit_results`, :mod:`hipwear.results_writer`).
They are written by the netCDF-C library (``netCDF4``: 0.06-0.07 s for a 65-node 15 MC file of
37 MB, against 0.27 s by ``h5netcdf``, whose set-up costs about 10 ms per variable; measured in
session 24) and read by ``h5netcdf``; both are netCDF-4 (HDF5) files.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import os
import shutil
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import __version__
from .cycle_records import CycleRecord
from .ehl import SteadyResult
from .errors import InvalidParameterError, ResultsFileError
from .gait import GaitProfile
from .grid import FloatArray
from .params import HipParams
from .simulation import CycleWear, LineageStart, PriorCycle, RestartState, Simulation, Snapshot
from .wear_params import RunSettings, WearLaw

log = logging.getLogger(__name__)

__all__ = [
    "SCHEMA_VERSION",
    "ResultsUpdate",
    "check_writable",
    "commit_results",
    "load_simulation",
    "open_results",
    "to_dataset",
    "write_results",
]

SCHEMA_VERSION = "2"
# versions this code reads: 1 (the restart state is the last update's) and 2 (``restart_update``)
_READABLE_VERSIONS = ("1", "2")
_GAIT_COLUMNS = ["t", "Fx", "Fy", "Fz", "FE", "AA", "IE"]


def _per_cycle(history: list[Snapshot], getter: Any) -> FloatArray:
    return np.array([getter(s) for s in history], dtype=float)


def to_dataset(sim: Simulation) -> xr.Dataset:
    """Return the results of ``sim`` (all updates so far) as an ``xarray.Dataset`` (module docstring).

    Raises
    ------
    ResultsFileError
        If no update has been run yet (nothing to save).
    """
    return ResultsUpdate.of(sim).dataset()


def _cycle_variables(history: list[Snapshot]) -> dict[str, xr.Variable]:
    """Return the variables over ``cycle`` (with the coordinate ``cycles``) of the updates ``history``."""
    records = [s.cycle for s in history]
    cyc = ("cycle",)
    cup_map = ("cycle", "theta", "phi")
    head_map = ("cycle", "theta_head", "phi_head")
    steps = ("cycle", "step")
    var = _variable
    rate = 1e9 * 1e6  # m^3 per cycle -> mm^3 per million cycles
    return {
        "interval": var(cyc, [s.interval for s in history], "cycles", "cycles added by this update"),
        "volume_cup": var(
            cyc, _per_cycle(history, lambda s: s.volume_cup_m3 * 1e9), "mm^3", "cup wear volume"
        ),
        "volume_head": var(
            cyc, _per_cycle(history, lambda s: s.volume_head_m3 * 1e9), "mm^3", "head wear volume"
        ),
        "max_depth_cup": var(
            cyc, _per_cycle(history, lambda s: s.max_depth_cup_m * 1e6), "um", "maximum cup wear depth"
        ),
        "max_depth_head": var(
            cyc, _per_cycle(history, lambda s: s.max_depth_head_m * 1e6), "um", "maximum head wear depth"
        ),
        "wear_rate_cup": var(
            cyc,
            _per_cycle(history, lambda s: s.cycle_wear.volume_cup_m3 * rate),
            "mm^3/MC",
            "cup wear rate of the periodic cycle",
        ),
        "wear_rate_head": var(
            cyc,
            _per_cycle(history, lambda s: s.cycle_wear.volume_head_m3 * rate),
            "mm^3/MC",
            "head wear rate of the periodic cycle",
        ),
        "cycles_solved": var(cyc, [s.cycles_solved for s in history], "cycles", "gait cycles solved"),
        "periodicity_change": var(
            cyc, [r.change for r in records], "1", "relative change against the cycle before"
        ),
        "seconds": var(cyc, _per_cycle(history, lambda s: s.seconds), "s", "wall time of the run so far"),
        "wear_depth_cup": var(cup_map, [s.wear_depth_cup * 1e6 for s in history], "um", "cup wear depth"),
        "wear_depth_head": var(head_map, [s.wear_depth_head * 1e6 for s in history], "um", "head wear depth"),
        "mean_pressure": var(
            cup_map, [r.mean_pressure_pa * 1e-6 for r in records], "MPa", "time-averaged pressure"
        ),
        "mean_film": var(cup_map, [r.mean_film_m * 1e9 for r in records], "nm", "time-averaged film"),
        "h_min": var(steps, [r.h_min_m * 1e9 for r in records], "nm", "minimum film thickness"),
        "h_central": var(steps, [r.h_central_m * 1e9 for r in records], "nm", "central film thickness"),
        "p_max": var(steps, [r.p_max_pa * 1e-6 for r in records], "MPa", "maximum pressure"),
        "load_error": var(steps, [r.load_error for r in records], "1", "relative load error"),
        "floor_fraction": var(
            steps, [r.floor_fraction for r in records], "1", "load fraction on floor nodes"
        ),
        "iterations": var(steps, [r.iterations for r in records], "1", "Newton iterations"),
        "eccentricity": var(
            ("cycle", "step", "component"),
            [r.eccentricity_m * 1e6 for r in records],
            "um",
            "head-centre position",
        ),
        "cycles": var(cyc, np.array([s.cycles for s in history], dtype=np.int64), "cycles", "cycles run"),
    }


def _variable(dims: tuple[str, ...], data: Any, units: str, long_name: str) -> xr.Variable:
    return xr.Variable(dims, np.asarray(data), {"units": units, "long_name": long_name})


def _fixed_variables(sim: Simulation, start: LineageStart | None = None) -> dict[str, xr.Variable]:
    """Return the variables not over ``cycle``: the restart state (copies), gait table, coordinates.

    ``start``: the state the restart variables hold (default ``sim.resume_state()``).
    """
    grid, head = sim.grid, sim.head_grid
    var = _variable
    fixed = _restart_vars(sim, start)
    fixed["gait_table"] = var(
        ("gait_row", "gait_column"),
        np.column_stack([sim.profile.t, sim.profile.force, sim.profile.angles_deg]),
        "s, N, deg",
        "gait profile rows: t, Fx, Fy, Fz, FE, AA, IE",
    )
    fixed |= {
        "t": var(("step",), np.array(sim.history[-1].cycle.t, dtype=float), "s", "time in the gait cycle"),
        "theta": var(("theta",), np.degrees(grid.theta), "deg", "cup polar angle"),
        "phi": var(("phi",), np.degrees(grid.phi), "deg", "cup azimuth"),
        "theta_head": var(("theta_head",), np.degrees(head.theta), "deg", "head polar angle"),
        "phi_head": var(("phi_head",), np.degrees(head.phi), "deg", "head azimuth"),
        "component": xr.Variable(("component",), np.array(["x", "y", "z"])),
        "gait_column": xr.Variable(("gait_column",), np.array(_GAIT_COLUMNS)),
    }
    return fixed


def _attributes(sim: Simulation) -> dict[str, Any]:
    return {
        "title": "hipwear wear simulation",
        "schema_version": SCHEMA_VERSION,
        "hipwear_version": __version__,
        "params": json.dumps(sim.params.to_dict()),
        "wear_law": json.dumps(sim.wear.to_dict()),
        "settings": json.dumps(sim.settings.to_dict()),
        "gait_name": sim.profile.name,
        "gait_source": sim.profile.source,
        "gait_period_s": float(sim.profile.period),
        "cycles_target": int(sim.settings.cycles),
        "complete": int(sim.finished),
        "seconds": float(sim.history[-1].seconds),
        "grid": int(sim.grid.n),
        "written": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


_COORDINATES = ("cycles", "t", "theta", "phi", "theta_head", "phi_head", "component", "gait_column")


@dataclass(frozen=True)
class ResultsUpdate:
    """What a results write takes from a simulation, independent of it from then on.

    Built by :meth:`of` on the simulation's thread (the wear depths it copies change in place as
    the run goes on); :func:`commit_results` can then write it from another thread.

    Attributes
    ----------
    history : tuple of Snapshot
        All updates so far (immutable snapshots).
    written : int
        Updates the file is expected to hold already (0: none; a full write).
    rows : dict
        The ``cycle`` variables of the updates after the first ``written``.
    fixed : dict
        The other variables (restart state, gait table, coordinates).
    attrs : dict
        The file's attributes.
    restart_source : weakref.ref or None
        A weak reference to the state the ``restart_*`` variables were taken from
        (:meth:`hipwear.Simulation.resume_state`).  Within a preconditioner lineage every update's
        results keep the same state object, so two updates whose references give the same live
        object hold the same restart variables (:class:`hipwear.results_writer.ResultsWriter`
        then does not write them again); a dead reference tells nothing.
    """

    history: tuple[Snapshot, ...]
    written: int
    rows: dict[str, xr.Variable]
    fixed: dict[str, xr.Variable]
    attrs: dict[str, Any]
    restart_source: Any = None

    def same_restart(self, source: Any) -> bool:
        """Whether this update's restart variables are known to be those of ``source``.

        ``source``: another update's :attr:`restart_source`; known where both give the same
        live state.
        """
        mine = None if self.restart_source is None else self.restart_source()
        theirs = None if source is None else source()
        return mine is not None and mine is theirs

    @classmethod
    def of(cls, sim: Simulation, written: int = 0) -> ResultsUpdate:
        """Take ``sim``'s results, the ``cycle`` rows from update ``written + 1`` on.

        Raises
        ------
        ResultsFileError
            No update has been run yet, or none after the first ``written``.
        """
        if not sim.history or sim.restart is None:
            raise ResultsFileError("no geometry update has been run yet: nothing to save")
        if not 0 <= written < len(sim.history):
            raise ResultsFileError(
                f"no update after the first {written} of {len(sim.history)}: nothing to append"
            )
        start = sim.resume_state()
        return cls(
            tuple(sim.history),
            int(written),
            _cycle_variables(sim.history[written:]),
            _fixed_variables(sim, start),
            _attributes(sim),
            weakref.ref(start),
        )

    def dataset(self, full: bool = False) -> xr.Dataset:
        """Return the dataset: that of the rows taken, or with ``full`` that of every update."""
        rows = _cycle_variables(list(self.history)) if full and self.written else self.rows
        variables = rows | self.fixed
        coords = {name: variables.pop(name) for name in _COORDINATES}
        return xr.Dataset(variables, coords=coords, attrs=self.attrs)


def _restart_vars(sim: Simulation, start: LineageStart | None = None) -> dict[str, xr.Variable]:
    start = sim.resume_state() if start is None else start
    restart = start.restart
    assert restart is not None
    steps = restart.steps
    doc = "restart state (SI, full precision): "
    field_dims = ("step", "theta", "phi")
    return {
        "restart_pressure": xr.Variable(
            field_dims, np.stack([s.pressure for s in steps]), {"units": "Pa", "long_name": doc + "p"}
        ),
        "restart_film": xr.Variable(
            field_dims, np.stack([s.film for s in steps]), {"units": "m", "long_name": doc + "h"}
        ),
        "restart_eccentricity": xr.Variable(
            ("step", "component"),
            np.stack([s.eccentricity_m for s in steps]),
            {"units": "m", "long_name": doc + "e"},
        ),
        "restart_h_min": xr.Variable(("step",), [s.h_min_m for s in steps], {"units": "m"}),
        "restart_h_central": xr.Variable(("step",), [s.h_central_m for s in steps], {"units": "m"}),
        "restart_cycle_volume": xr.Variable((), restart.cycle_volume_m3, {"units": "m^3"}),
        "restart_depth_cup": xr.Variable(("theta", "phi"), np.array(start.cup_depth), {"units": "m"}),
        "restart_depth_head": xr.Variable(
            ("theta_head", "phi_head"), np.array(start.head_depth), {"units": "m"}
        ),
        "restart_update": xr.Variable(
            (),
            np.int64(start.updates),
            {"long_name": "updates done at the restart state (a resume repeats those after it)"},
        ),
    } | _prior_vars(restart.prior)


def _prior_vars(prior: PriorCycle | None) -> dict[str, xr.Variable]:
    """Return the variables of the extrapolated warm start's earlier cycle (:class:`PriorCycle`), if any."""
    if prior is None:
        return {}
    doc = "restart state (SI, full precision), the periodic cycle of the update before: "
    out = {
        "restart_prior_pressure": xr.Variable(
            ("step", "theta", "phi"), prior.pressure, {"units": "Pa", "long_name": doc + "p"}
        ),
        "restart_prior_eccentricity": xr.Variable(
            ("step", "component"), prior.eccentricity_m, {"units": "m", "long_name": doc + "e"}
        ),
        "restart_prior_start_film": xr.Variable(
            ("theta", "phi"), prior.start_film, {"units": "m", "long_name": doc + "h at the start step"}
        ),
    }
    split = "h before the split pass's second half"
    if prior.split_film is not None and prior.split_step is not None:
        # ``step``: the step whose film it is (a split elsewhere does not use it)
        out["restart_prior_split_film"] = xr.Variable(
            ("theta", "phi"),
            prior.split_film,
            {"units": "m", "long_name": doc + split, "step": np.int64(prior.split_step)},
        )
        if prior.earlier_split_films:
            earlier = f"restart state (SI, full precision): {split} in the updates before that, oldest first"
            out["restart_prior_earlier_split_films"] = xr.Variable(
                ("earlier_update", "theta", "phi"),
                np.stack(prior.earlier_split_films),
                {"units": "m", "long_name": earlier, "step": np.int64(prior.split_step)},
            )
    return out


def check_writable(path: str | Path, force: bool = False) -> Path:
    """Check that a results file can be written at ``path``; return it as a :class:`Path`.

    Raises
    ------
    ResultsFileError
        The file exists and ``force`` is False, the folder does not exist or is not writable,
        or ``path`` is a folder.
    """
    target = Path(path)
    if target.is_dir():
        raise ResultsFileError(f"output {target} is a folder; give a file name such as runs/h28.nc")
    if target.exists() and not force:
        raise ResultsFileError(f"output {target} exists; use --force to overwrite or --resume to continue it")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise ResultsFileError(f"output folder {folder} does not exist; create it first")
    if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise ResultsFileError(f"output {target} is not writable")
    return target


def write_results(sim: Simulation, path: str | Path, written: int = 0) -> Path:
    """Write ``sim``'s results atomically: to a temporary file beside ``path``, then rename.

    A crash (even SIGKILL) during the write leaves the previous complete file (or none) at
    ``path``, never a truncated one.

    Parameters
    ----------
    sim : Simulation
        The simulation, after at least one update.
    path : str or Path
        The results file.
    written : int, optional
        The file at ``path`` is this simulation's, written by an earlier call with its first
        ``written`` updates: the new file is then a copy of it with the later updates appended
        (:func:`commit_results`).  0 (default): a full write.

    Returns
    -------
    Path
        ``path``.
    """
    return commit_results(ResultsUpdate.of(sim, written), path)


def commit_results(update: ResultsUpdate, path: str | Path) -> Path:
    """Write the results ``update`` to ``path`` atomically (temporary file beside it, fsync, rename).

    With ``update.written`` > 0 the temporary file is a copy of the file at ``path`` with the
    updates after the first ``written`` appended along ``cycle`` (an unlimited dimension) and the
    restart state and attributes replaced: the same dataset as a full write at a fraction of the
    cost (65 nodes, 150 updates: the copy about 9 ms and the appending about 10 ms of CPU, against
    about 50 ms to stack and encode the whole history).  A file that does not hold ``written``
    updates ending at the ``written``-th of ``update.history``, or whose variables differ, is
    rewritten in full.

    Raises
    ------
    ResultsFileError
        The file cannot be written.
    """
    target = Path(path)
    remove_stale_files(target)
    tmp = temporary_file(target)
    try:
        write_into(update, target, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        raise ResultsFileError(f"cannot write results to {target}: {exc}") from exc
    finally:
        if tmp.exists():
            tmp.unlink()
    return target


def temporary_file(target: Path, role: str = "") -> Path:
    """Return this process's hidden temporary file beside ``target`` (``role`` names one of several)."""
    return target.with_name(f".{target.name}.{os.getpid()}{'.' + role if role else ''}.tmp")


def remove_stale_files(target: Path) -> None:
    """Remove the hidden temporary files of ``target`` that other processes left (a killed writer)."""
    own = f".{target.name}.{os.getpid()}."
    for stale in target.parent.glob(f".{target.name}.*.tmp"):
        if not stale.name.startswith(own):
            stale.unlink(missing_ok=True)


def write_into(
    update: ResultsUpdate,
    source: Path,
    dest: Path,
    unchanged: frozenset[str] = frozenset(),
    holds: int | None = None,
    full: bool = True,
) -> bool:
    """Write the results file of ``update`` as ``dest``: ``source`` with the new rows appended, or in full.

    ``holds``: the updates ``source`` holds (default ``update.written``; more where ``update``'s
    rows begin earlier, :func:`_append`); ``unchanged``: restart variables that ``source`` holds
    with the values of ``update`` already (not written again).  A full write where
    ``update.written`` is 0 or ``source`` is not the file the append expects; with ``full``
    False none: then False is returned (``dest`` holds nothing of use).
    """
    if update.written and _append(update, source, dest, unchanged, holds):
        return True
    if not full:
        return False
    update.dataset(full=True).to_netcdf(dest, engine="netcdf4", unlimited_dims=["cycle"])
    return True


def _append(
    update: ResultsUpdate,
    target: Path,
    tmp: Path,
    unchanged: frozenset[str] = frozenset(),
    holds: int | None = None,
) -> bool:
    """Write ``tmp`` as ``target`` with the rows of ``update`` appended (:func:`commit_results`).

    ``tmp`` may be ``target`` itself (an append in place, no copy: :mod:`hipwear.results_writer`);
    ``holds`` is the updates ``target`` holds (default ``update.written``; at least that many: the
    rows of the updates after it are appended); the restart variables named in ``unchanged`` are
    not written.  Returns False where ``target`` is not the file that a full write of its first
    ``holds`` updates made (nothing was written then), or where a write failed (``tmp`` then holds
    nothing of use).
    """
    import netCDF4

    written, end = update.written if holds is None else holds, len(update.history)
    if not target.is_file() or not update.written <= written < end:
        return False
    offset = written - update.written  # the rows of update.rows that the file holds already
    if target != tmp:
        shutil.copyfile(target, tmp)
    try:
        with netCDF4.Dataset(tmp, "a") as nc:
            if (
                "cycle" not in nc.dimensions
                or not nc.dimensions["cycle"].isunlimited()
                or len(nc.dimensions["cycle"]) != written
                or "cycles" not in nc.variables
                or int(nc.variables["cycles"][written - 1]) != update.history[written - 1].cycles
                or set(nc.variables) != set(update.rows) | set(update.fixed)
            ):
                return False
            restart = {
                name: v
                for name, v in update.fixed.items()
                if name.startswith("restart_") and name not in unchanged
            }
            if any(nc.variables[name].shape != v.shape for name, v in restart.items()):
                return False  # a restart variable changed size (the earlier split films: 1, then 2)
            for name, variable in update.rows.items():
                nc.variables[name][written:end] = variable.values[offset:]
            for name, variable in restart.items():
                nc.variables[name][...] = variable.values
                nc.variables[name].setncatts(variable.attrs)
            nc.setncatts(update.attrs)
    except (OSError, RuntimeError, KeyError, IndexError, ValueError) as exc:  # not the file we wrote
        log.warning("%s: cannot append to it (%s); writing it in full", target, exc)
        return False
    return True


def open_results(path: str | Path) -> xr.Dataset:
    """Open and load a results file, checking its schema version.

    Raises
    ------
    ResultsFileError
        Missing, unreadable, not a hipwear results file, or another schema version.
    """
    source = Path(path)
    if not source.is_file():
        raise ResultsFileError(f"results file {source} does not exist")
    try:
        with xr.open_dataset(source, engine="h5netcdf") as ds:
            loaded = ds.load()
    except (OSError, ValueError) as exc:
        raise ResultsFileError(f"cannot read results file {source}: {exc}") from exc
    version = loaded.attrs.get("schema_version")
    if version is None:
        raise ResultsFileError(f"{source} is not a hipwear results file (no schema_version attribute)")
    if str(version) not in _READABLE_VERSIONS:
        raise ResultsFileError(
            f"{source} has results schema version {version}; "
            f"this hipwear ({__version__}) reads versions {', '.join(_READABLE_VERSIONS)}"
        )
    return loaded


def _record(ds: xr.Dataset, k: int) -> CycleRecord:
    """Rebuild the CycleRecord of update ``k`` from the file (SI units; step times not stored: NaN)."""
    row = ds.isel(cycle=k)
    mean_p = row["mean_pressure"].values * 1e6
    mean_h = row["mean_film"].values * 1e-9
    i = int(np.argmin(np.abs(ds["theta"].values - 90.0)))
    n_steps = ds.sizes["step"]
    return CycleRecord(
        index=0,
        t=ds["t"].values.astype(float),
        h_min_m=row["h_min"].values * 1e-9,
        h_central_m=row["h_central"].values * 1e-9,
        p_max_pa=row["p_max"].values * 1e6,
        eccentricity_m=row["eccentricity"].values * 1e-6,
        load_error=row["load_error"].values.astype(float),
        floor_fraction=row["floor_fraction"].values.astype(float),
        iterations=row["iterations"].values.astype(np.int64),
        step_seconds=np.full(n_steps, math.nan),
        mean_pressure_pa=mean_p,
        mean_film_m=mean_h,
        section_phi_deg=ds["phi"].values.astype(float),
        section_pressure_pa=mean_p[i].copy(),
        section_film_m=mean_h[i].copy(),
        change=float(row["periodicity_change"].values),
    )


def _history(ds: xr.Dataset) -> list[Snapshot]:
    history: list[Snapshot] = []
    previous_cup = np.zeros((ds.sizes["theta"], ds.sizes["phi"]))
    previous_head = np.zeros((ds.sizes["theta_head"], ds.sizes["phi_head"]))
    for k in range(ds.sizes["cycle"]):
        row = ds.isel(cycle=k)
        cup = row["wear_depth_cup"].values * 1e-6
        head = row["wear_depth_head"].values * 1e-6
        interval = int(row["interval"].values)
        wear = CycleWear(
            cup=(cup - previous_cup) / interval,
            head=(head - previous_head) / interval,
            volume_cup_m3=float(row["wear_rate_cup"].values) * 1e-15,
            volume_head_m3=float(row["wear_rate_head"].values) * 1e-15,
        )
        history.append(
            Snapshot(
                index=k + 1,
                cycles=int(row["cycles"].values),
                interval=interval,
                volume_cup_m3=float(row["volume_cup"].values) * 1e-9,
                volume_head_m3=float(row["volume_head"].values) * 1e-9,
                max_depth_cup_m=float(row["max_depth_cup"].values) * 1e-6,
                max_depth_head_m=float(row["max_depth_head"].values) * 1e-6,
                wear_depth_cup=cup,
                wear_depth_head=head,
                cycle=_record(ds, k),
                cycle_wear=wear,
                cycles_solved=int(row["cycles_solved"].values),
                seconds=float(row["seconds"].values),
            )
        )
        previous_cup, previous_head = cup, head
    return history


def load_simulation(path: str | Path, cycles: int | None = None) -> Simulation:
    """Rebuild a :class:`Simulation` from a results file, ready to continue (``--resume``).

    The simulation is put in the file's restart state, the state after update
    ``restart_update``: the start of the run's last preconditioner lineage
    (:mod:`hipwear.simulation`).  Its next updates repeat the file's later ones (to the bits, as
    the uninterrupted run computed them; :attr:`Simulation.file_history` holds the file's
    snapshots) before the run goes on, so that a resumed run equals an uninterrupted one.

    Parameters
    ----------
    path : str or Path
        Results file written by :func:`write_results`.
    cycles : int, optional
        New total number of cycles (>= the cycles already run); the file's target when omitted.

    Raises
    ------
    ResultsFileError
        Unreadable file or other schema version.
    InvalidParameterError
        ``cycles`` below the cycles already run.
    """
    ds = open_results(path)
    try:
        params = HipParams.from_dict(json.loads(ds.attrs["params"]))
        # files from before the implicit update existed were run with the explicit one
        wear = WearLaw.from_dict({"update_scheme": "explicit"} | json.loads(ds.attrs["wear_law"]))
        settings = RunSettings.from_dict(json.loads(ds.attrs["settings"]))
    except (KeyError, json.JSONDecodeError) as exc:
        raise ResultsFileError(f"{path}: parameter attributes missing or unreadable ({exc})") from exc
    done = int(ds["cycles"].values[-1])
    if cycles is not None:
        if cycles < done:
            raise InvalidParameterError(
                f"cycles = {cycles:g} is below the {done:g} cycles already run in {path}"
            )
        settings.cycles = int(cycles)
    table = ds["gait_table"].values
    profile = GaitProfile(
        table[:, 0],
        table[:, 1:4],
        table[:, 4:],
        float(ds.attrs["gait_period_s"]),
        str(ds.attrs["gait_name"]),
        str(ds.attrs["gait_source"]),
    )
    sim = Simulation(params, wear, settings, profile=profile)
    grid = sim.grid
    if grid.n != ds.sizes["theta"]:
        raise ResultsFileError(f"{path}: grid {ds.sizes['theta']} in the file, {grid.n} in its parameters")
    steps = tuple(
        SteadyResult(
            grid=grid,
            pressure=ds["restart_pressure"].values[k],
            film=ds["restart_film"].values[k],
            deformation=None,
            h_min_m=float(ds["restart_h_min"].values[k]),
            h_central_m=float(ds["restart_h_central"].values[k]),
            p_max_pa=float(ds["restart_pressure"].values[k].max()),
            eccentricity_m=ds["restart_eccentricity"].values[k],
            load_error=math.nan,
            floor_fraction=math.nan,
            residual_reduction=math.nan,
            iterations=0,
            work_units=0,
            seconds=0.0,
            converged=True,
            kernel=params.numerics.kernel,
            n_floor_nodes=0,
        )
        for k in range(ds.sizes["step"])
    )
    record = CycleRecord.from_steps(0, sim.solver.times, list(steps))
    prior = None
    if "restart_prior_pressure" in ds:
        # the split films only where they are of the step this run splits before (files written
        # before session 36 do not say which: theirs is the step before the split of the same rule)
        here = sim.solver.split_step - 1
        split = ds["restart_prior_split_film"] if "restart_prior_split_film" in ds else None
        split_step = None if split is None else int(split.attrs.get("step", here))
        if split_step != here:
            split = split_step = None
        prior = PriorCycle(
            pressure=ds["restart_prior_pressure"].values,
            eccentricity_m=ds["restart_prior_eccentricity"].values,
            start_film=ds["restart_prior_start_film"].values,
            split_film=None if split is None else split.values,
            earlier_split_films=(
                tuple(ds["restart_prior_earlier_split_films"].values)
                if split is not None and "restart_prior_earlier_split_films" in ds
                else ()
            ),
            split_step=split_step,
        )
    restart = RestartState(steps, record, float(ds["restart_cycle_volume"].values), prior)
    history = _history(ds)
    # the restart state is that after update ``restart_update`` (schema 1: the last update's)
    start = int(ds["restart_update"].values) if "restart_update" in ds else len(history)
    if not 1 <= start <= len(history):
        raise ResultsFileError(f"{path}: restart_update = {start} outside 1..{len(history)}")
    sim.restore(
        history[:start],
        ds["restart_depth_cup"].values,
        ds["restart_depth_head"].values,
        restart,
        history[start - 1].seconds,
    )
    sim.file_history = [*sim.history, *(sim.kept(snapshot) for snapshot in history[start:])]
    if start < len(history):
        log.info(
            "%s: resuming after update %d, the start of its preconditioner lineage; updates %d-%d are "
            "repeated (they reused its preconditioners) before the run goes on",
            path,
            start,
            start + 1,
            len(history),
        )
    return sim
