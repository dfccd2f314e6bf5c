"""Wear-rate tables from results files (model.md 7.2, 10.2: the paper's Table 2 layout).

The wear rate of million-cycle k (MC k) is the accumulated-volume difference
``V(k 1e6) - V((k - 1) 1e6)`` per surface (mm^3/MC); V between geometry updates is interpolated
linearly in the number of cycles, starting from V(0) = 0.  Only whole million cycles inside
the run are reported.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import xarray as xr

from .errors import InvalidParameterError, ResultsFileError

__all__ = [
    "REPORT_MC",
    "format_report",
    "plot_wear_curves",
    "report_data",
    "wear_coefficient",
    "wear_rates_per_mc",
]

REPORT_MC = (1, 2, 4, 6, 8, 12, 15)
MC = 1_000_000


def wear_rates_per_mc(cycles: Any, volume_mm3: Any) -> list[float]:
    """Return the wear rate of each whole million cycles run (mm^3/MC).

    Parameters
    ----------
    cycles : array_like, shape (m,)
        Cycles run at each geometry update (increasing).
    volume_mm3 : array_like, shape (m,)
        Accumulated volume at those updates (mm^3).

    Returns
    -------
    list of float
        ``[V(1 MC) - V(0), V(2 MC) - V(1 MC), ...]`` for every MC up to the last update.
    """
    n = np.concatenate([[0.0], np.asarray(cycles, dtype=float)])
    v = np.concatenate([[0.0], np.asarray(volume_mm3, dtype=float)])
    whole = int(n[-1] // MC)
    marks = np.arange(whole + 1) * float(MC)
    at = np.interp(marks, n, v)
    return [float(x) for x in np.diff(at)]


def report_data(ds: xr.Dataset) -> dict[str, Any]:
    """Return the report of a results dataset as a JSON-ready dict (keys: issue 4 contract).

    Keys: ``wear_rate_mm3_per_MC`` (cup, one value per whole MC run), ``wear_rate_head_mm3_per_MC``,
    ``table`` (rows at :data:`REPORT_MC` inside the run: ``MC``, cup and head rates and % of the
    first), ``volume_cup_mm3``, ``volume_head_mm3``, ``max_depth_cup_um``, ``max_depth_head_um``
    (at the end), ``cycles``, ``complete``, ``seconds`` (wall time of the run), ``grid``,
    ``gait``, ``volume_mismatch`` (|V_cup - V_head| / V_cup at the end), ``updates`` (geometry
    updates), ``update_interval`` (DN, cycles), ``max_deposit_nm`` (the deposit limit per
    update, None when off) and ``update_scheme`` (``explicit`` or ``implicit``; files written
    before the option existed are explicit).
    """
    cycles = ds["cycles"].values
    law = json.loads(ds.attrs.get("wear_law", "{}"))
    cup = wear_rates_per_mc(cycles, ds["volume_cup"].values)
    head = wear_rates_per_mc(cycles, ds["volume_head"].values)
    table = []
    for k in REPORT_MC:
        if k <= len(cup):
            table.append(
                {
                    "MC": k,
                    "cup_mm3_per_MC": cup[k - 1],
                    "head_mm3_per_MC": head[k - 1],
                    "cup_percent_of_first": 100.0 * cup[k - 1] / cup[0] if cup[0] > 0 else math.nan,
                    "head_percent_of_first": 100.0 * head[k - 1] / head[0] if head[0] > 0 else math.nan,
                }
            )
    v_cup = float(ds["volume_cup"].values[-1])
    v_head = float(ds["volume_head"].values[-1])
    return {
        "wear_rate_mm3_per_MC": cup,
        "wear_rate_head_mm3_per_MC": head,
        "table": table,
        "volume_cup_mm3": v_cup,
        "volume_head_mm3": v_head,
        "max_depth_cup_um": float(ds["max_depth_cup"].values[-1]),
        "max_depth_head_um": float(ds["max_depth_head"].values[-1]),
        "volume_mismatch": abs(v_cup - v_head) / v_cup if v_cup > 0 else math.nan,
        "cycles": int(cycles[-1]),
        "complete": bool(int(ds.attrs.get("complete", 0))),
        "seconds": float(ds.attrs.get("seconds", math.nan)),
        "grid": int(ds.sizes["theta"]),
        "gait": str(ds.attrs.get("gait_name", "")),
        "updates": int(ds.sizes["cycle"]),
        "update_interval": law.get("update_interval"),
        "max_deposit_nm": law.get("max_deposit"),
        "update_scheme": law.get("update_scheme", "explicit"),
    }


def format_report(data: dict[str, Any], title: str = "") -> str:
    """Return the human-readable report of :func:`report_data` output."""
    lines = [title] if title else []
    state = "complete" if data["complete"] else "incomplete"
    lines.append(
        f"  {data['cycles']:,} cycles ({state}), grid {data['grid']}, gait {data['gait']}, "
        f"{data['seconds']:.1f} s wall time"
    )
    if data.get("update_interval") is not None:
        limit = data.get("max_deposit_nm")
        lines.append(
            f"  {data['updates']} {data.get('update_scheme', 'explicit')} geometry updates, "
            f"DN = {data['update_interval']:g} cycles"
            + (f", at most {limit:g} nm deposited per update" if limit is not None else "")
        )
    if data["table"]:
        lines.append("  wear rate (mm^3 per million cycles)")
        lines.append(f"  {'MC':>4} {'cup':>12} {'% of 1st':>9} {'head':>12} {'% of 1st':>9}")
        for row in data["table"]:
            lines.append(
                f"  {row['MC']:>4} {row['cup_mm3_per_MC']:>12.5g} {row['cup_percent_of_first']:>8.1f}% "
                f"{row['head_mm3_per_MC']:>12.5g} {row['head_percent_of_first']:>8.1f}%"
            )
    else:
        lines.append("  (shorter than one million cycles: no per-MC wear rates)")
    lines.append(
        f"  volume: cup {data['volume_cup_mm3']:.5g} mm^3, head {data['volume_head_mm3']:.5g} mm^3 "
        f"(differ by {100 * data['volume_mismatch']:.2f} %)"
    )
    lines.append(
        f"  max depth: cup {data['max_depth_cup_um']:.4g} um, head {data['max_depth_head_um']:.4g} um"
    )
    return "\n".join(lines)


def wear_coefficient(ds: xr.Dataset) -> float:
    """Wear coefficient k_w (mm^3/(N m)) of a results file's run (its ``wear_law`` attribute)."""
    try:
        return float(json.loads(ds.attrs["wear_law"])["coefficient"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ResultsFileError(f"results file without a readable wear coefficient ({exc})") from exc


def plot_wear_curves(
    datasets: list[xr.Dataset], labels: list[str], path: str, against: str = "cycles"
) -> None:
    """Save a figure of wear volume and wear rate per MC against cycles for several runs (PNG, SVG, PDF).

    ``against="cycles"``: left, accumulated volume of cup (solid) and head (dashed) against
    millions of cycles; right, cup wear rate of each whole MC (:func:`wear_rates_per_mc`), or, for
    runs shorter than one MC, the periodic cycle's rate at each update.  ``against="kwn"``: the
    wear-coefficient scaling plot of model.md 10.3: volumes (left) and maximum depths of cup
    (solid) and head (dashed, right) against k_w N (mm^3/(N m)), on which runs with different
    k_w coincide when the wear depends on k_w and N only through their product.  Drawn headless
    with matplotlib's Agg backend.
    """
    if against not in ("cycles", "kwn"):
        raise InvalidParameterError(f"against = {against!r}: must be 'cycles' or 'kwn'")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_v, ax_r) = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    for ds, label in zip(datasets, labels, strict=True):
        scale = wear_coefficient(ds) if against == "kwn" else 1.0 / MC
        x0 = np.concatenate([[0.0], ds["cycles"].values * scale])
        (line,) = ax_v.plot(x0, np.concatenate([[0.0], ds["volume_cup"].values]), label=f"{label} cup")
        head = np.concatenate([[0.0], ds["volume_head"].values])
        ax_v.plot(x0, head, "--", color=line.get_color(), label=f"{label} head")
        if against == "kwn":
            for surface, style in (("cup", "-"), ("head", "--")):
                depth = np.concatenate([[0.0], ds[f"max_depth_{surface}"].values])
                ax_r.plot(x0, depth, style, color=line.get_color(), label=f"{label} {surface}")
            continue
        rates = wear_rates_per_mc(ds["cycles"].values, ds["volume_cup"].values)
        if rates:
            ax_r.plot(np.arange(1, len(rates) + 1), rates, "o-", color=line.get_color(), label=label)
        else:
            ax_r.plot(x0[1:], ds["wear_rate_cup"].values, "o-", color=line.get_color(), label=label)
    if against == "kwn":
        ax_v.set_xlabel("$k_w N$ (mm$^3$/(N m))")
        ax_r.set_xlabel("$k_w N$ (mm$^3$/(N m))")
        ax_r.set_ylabel("maximum wear depth ($\\mu$m)")
    else:
        ax_v.set_xlabel("cycles (millions)")
        ax_r.set_xlabel("million cycles")
        ax_r.set_ylabel("cup wear rate (mm$^3$/MC)")
    ax_v.set_ylabel("wear volume (mm$^3$)")
    ax_r.set_ylim(bottom=0.0)
    for ax in (ax_v, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
