"""hipwear: wear of metal-on-metal hip replacements.

Transient elastohydrodynamic lubrication of the ball-in-socket joint coupled with a
film-dependent Archard wear law (Gao, Dowson & Hewson 2017).  The public API::

    from hipwear import get_preset, OperatingPoint, solve_steady

    params = get_preset("head28")
    result = solve_steady(params, OperatingPoint(load=3000.0, omega=2.0))

    sim = Simulation(params, WearLaw(), RunSettings(cycles=15_000_000))   # wear over 15 MC
    for snapshot in sim.snapshots():                                     # one per geometry update
        write_results(sim, "h28.nc")

Importing :mod:`hipwear` is light: the parameter classes, presets and grid load at once; the
solvers (:func:`solve_steady`, :func:`solve_dry_grid`, ...) and with them numba load on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from . import _threads, errors  # noqa: F401 (_threads first: BLAS threads before NumPy loads)
from .grid import CupGrid
from .params import Geometry, HipParams, Lubricant, Material, Numerics, OperatingPoint
from .presets import PRESETS, get_preset

if TYPE_CHECKING:
    from .dry import solve_dry_axisymmetric, solve_dry_grid
    from .ehl import SteadyResult, solve_steady
    from .gait import GaitProfile, load_profile
    from .results import load_simulation, open_results, write_results
    from .simulation import Simulation, Snapshot
    from .transient import CycleResult, CycleSolver
    from .wear_params import RunSettings, WearLaw

__version__ = "0.1.0"

__all__ = [
    "PRESETS",
    "CupGrid",
    "CycleResult",
    "CycleSolver",
    "GaitProfile",
    "Geometry",
    "HipParams",
    "Lubricant",
    "Material",
    "Numerics",
    "OperatingPoint",
    "RunSettings",
    "Simulation",
    "Snapshot",
    "SteadyResult",
    "WearLaw",
    "__version__",
    "errors",
    "get_preset",
    "load_profile",
    "load_simulation",
    "open_results",
    "solve_dry_axisymmetric",
    "solve_dry_grid",
    "solve_steady",
    "write_results",
]

# Public names whose modules compile numba kernels: imported on first attribute access.
_LAZY: dict[str, str] = {
    "solve_steady": "ehl",
    "SteadyResult": "ehl",
    "solve_dry_grid": "dry",
    "solve_dry_axisymmetric": "dry",
    "CycleSolver": "transient",
    "CycleResult": "transient",
    "GaitProfile": "gait",
    "load_profile": "gait",
    "Simulation": "simulation",
    "Snapshot": "simulation",
    "RunSettings": "wear_params",
    "WearLaw": "wear_params",
    "load_simulation": "results",
    "open_results": "results",
    "write_results": "results",
}


def __getattr__(name: str) -> Any:
    module_name = _LAZY.get(name)
    if module_name is None:
        raise AttributeError(f"module 'hipwear' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module_name}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
